# drow-run on the real labelled recordings (../shared/realdata/labelled/): one laser, a standing
# robot without odometry. The laser is taken as the base (mount = identity), so tracks are in
# the laser's frame, which is odom for a robot that never moves.
lasers:
  - {topic: /training_scan, mount: [0.0, 0.0, 0.0]}
odometry:
  source: stationary
