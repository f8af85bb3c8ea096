# Detector config of the shipped default model (drow_detect/weights/default.pt), the one
# config/train_real_mix.yaml trains: config/detector.yaml's classes, cutout and labels, the voting
# that `drow-eval tune` picked for the previous default (40 TPE trials on the real tuning file
# leigh_walking_person_3 and the simulator's validation split), and per-class offsets.
# Keys not given take config/detector.yaml's defaults.
classes: [wheelchair, walker, person]

network:
  offsets: per_class        # one (dx, dy) per class: a walker votes at its frame's centre, its user's legs at
                            # theirs (simulator test walker AP at 0.3 m 0.114 -> 0.171; model card)

labels:
  radius:
    wheelchair: 0.6
    walker: 0.75
    person: 0.35

voting:
  threshold: 0.3055916506290865
  class_weights:
    background: 0.1958269057095397
    wheelchair: 0.5750460721385686
    walker: 0.8163615596635081
    person: 0.5205255413319956
  blur_sigma: 2.513735543674165
  refine_peaks: true
  reference_increment_deg: 0.5
