# Partial simulator config: 768 beams over 270 deg at 0.352 deg, 11 m range (the Hokuyo
# UTM-class lasers of the real Leigh recordings); used for training on real geometries.
sensor:
  n_beams: 768
  angle_min_deg: -135.0
  angle_increment_deg: 0.3515625
  range_max: 11.0
