# The temporal DROW detector (drow_detect/weights/temporal.pt): keys not given here take the
# defaults of config/detector.yaml. Not in the seed paper: the public DROW code's temporal
# follow-up (DR-SPAAM's "DROW3, T = 5" baseline) feeds past scans as extra input channels.
#
# Five scans per input, the current one and the four before it (0.32 s at the S300's 12.5 Hz):
# in a paired pilot (4,000 annotated training scans, 1,500 batches, untuned voting; before the
# one-beam hole filling of drow_detect.temporal) this gave
# on the validation split agnostic AP 0.628 against 0.616 for one scan, and wheelchair 0.654 /
# 0.618, walker 0.194 / 0.165, person 0.516 / 0.465.

temporal:
  scans: 5
  stride: 1
  laser_mount: [0.25, 0.0, 0.0]   # the simulated robot's laser (config/sim.yaml sensor.mount_x/y/yaw)

network:
  offsets: per_class    # one (dx, dy) per class (not in the paper): same recipe, test split at 0.5 m
                        # walker AP 0.509 against 0.447 with the paper's shared offsets, agnostic
                        # 0.711 / 0.707, wheelchair 0.717 / 0.698, person 0.656 / 0.662
