# The recipe of the shipped real-data model (drow_detect/weights/default.pt since issue 11): the
# previous simulator-only model fine-tuned on the simulator's splits mixed with real recordings of
# stationary robots, with per-class offsets (config/detector_real_mix.yaml; sim_only.pt's shared
# offset pair starts every class's). Keys not given take config/train.yaml's defaults.
#
# Real data (../shared/realdata, see labelled/README.md): the four *training* files give person
# windows inside their labelling region and static-structure background everywhere; the unlabelled
# leigh_people_walking.mcap (a stationary robot) gives static background only. The tuning file
# (leigh_walking_person_3) gives the second validation loss. Validation-only files
# (leigh_walking_person_6/7, mir_legs_back, mir_two_scanners) and the empty room are never used.

train_data:
  - out/data3/train                                  # drow-sim, 0.5 deg (the DROW S300 geometry)
  - out/data_res_0.25deg/train                       # drow-sim --config config/sim_profiles/laser_0.25deg.yaml
  - out/data_res_0.35deg/train                       # ... laser_0.35deg.yaml (768 beams, 11 m)
  - out/data_res_1deg/train                          # ... laser_1deg.yaml
  - out/data_varied/train                            # drow-sim --config config/sim_varied.yaml: sensors, heights, object variants
val_data: [out/data3/val]
detector_config: config/detector_real_mix.yaml      # per-class offsets; the voting of the previous default
init_weights: drow_detect/weights/sim_only.pt        # the simulator-only model this run starts from
epochs: 16                                           # 16 x 400 = 6,400 batches of 1024 windows
batches_per_epoch: 400
optimiser:
  name: adam
  lr: 3.0e-4
  schedule: cosine                                   # 3e-4 down to 3e-6
  final_lr_factor: 0.01
real:
  files:
    - ../shared/realdata/labelled/leigh_walking_person_1.mcap
    - ../shared/realdata/labelled/leigh_walking_person_2.mcap
    - ../shared/realdata/labelled/leigh_walking_person_4.mcap
    - ../shared/realdata/labelled/mir_legs_front.mcap
    - ../shared/realdata/leigh_people_walking.mcap
  val_files:
    - ../shared/realdata/labelled/leigh_walking_person_3.mcap
  share: 0.2                                         # a fifth of the object and of the background draws are real
  hard_negative_share: 0.5                           # half the real background draws: mined hard negatives
  hard_negative_every: 5
