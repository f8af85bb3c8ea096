# Partial simulator config: a coarse 1 deg laser over 270 deg (cheap 2D lidars); used for training
# scale invariance of the detector's scores.
sensor:
  n_beams: 271
  angle_min_deg: -135.0
  angle_increment_deg: 1.0
