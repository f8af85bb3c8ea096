# Partial simulator config (keys not given take config/sim.yaml's defaults): the same world seen by
# a laser at 0.25 deg (a 270 deg SICK S300/TiM-class scanner); used for training scale invariance.
sensor:
  n_beams: 1081
  angle_min_deg: -135.0
  angle_increment_deg: 0.25
