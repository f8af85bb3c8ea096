# The perception pipeline for ../shared/realdata/mir_two_scanners.mcap: a MiR robot with two SICK
# scanners whose mounts the log does not hold (its /tf has odom -> base_footprint only).
# The keys are those of config/fusion.yaml (see fusion/config.py); only lasers, base_frame and
# odometry.source differ from it (no footprint or beam masks: the nearest returns in the log
# are 0.86 m from the back scanner and 1.7 m from the front one, none on the robot itself).
#
#   drow-run ../shared/realdata/mir_two_scanners.mcap --out out/mir.mcap \
#            --config config/fusion_mir.yaml --plot out/mir.png

lasers:
  # front: the nominal pose of front_laser_link on a MiR 100 in the public mir_robot ROS package
  # (mir_description/urdf/include/mir_100_v1.urdf.xacro, joint base_link_to_front_laser_joint:
  # xyz 0.4288 0.2358, yaw pi/4; base_footprint -> base_link is the identity there).
  - {topic: front_laser_link, mount: [0.4288, 0.2358, 0.785398]}
  # back: the front mount composed with back_laser_link's pose in front_laser_link's frame as
  # estimated from this log by scan matching,
  #   drow-mount ../shared/realdata/mir_two_scanners.mcap --reference front_laser_link \
  #              --laser back_laser_link --reference-mount 0.4288 0.2358 0.785398
  # which gives x -0.8995 m, y 0.2325 m, yaw -179.48 deg (RMS 0.015 m, 36 % inliers, 60 pairs,
  # std over pairs 5 mm / 3 mm / 0.1 deg). The URDF's nominal back pose, (-0.3548, -0.2352,
  # -3 pi/4), i.e. (-0.8871, 0.2210, 180 deg) relative to the front, is 1.7 cm and 0.5 deg
  # away from it and fits this log's scans worse (RMS 0.025 m).
  - {topic: back_laser_link, mount: [-0.3716, -0.2358, -2.347049]}
footprint: []         # the robot's outline in the base frame; none needed (see above)
deskew: true          # each detection to odom with the base pose at its own beam's time
base_frame: base_footprint  # the child of odom in the log's /tf
odometry:
  source: tf          # /tf odom -> base_footprint (the robot stands still in this recording)
  topic: null
  odom_frame: odom
  tolerance_s: 0.1
  max_gap_s: 0.5
  max_jump_m: 1.0
  max_turn_deg: 45.0
model: null           # detector checkpoint; null: the shipped default
precision: auto       # detector arithmetic: bfloat16 on CPUs with AMX, else float32
tracker_config: null  # tracker YAML; null: config/tracker.yaml
object_radius_m: {wheelchair: 0.6, walker: 0.4, person: 0.3}
reorder_window_s: 0.1 # two interleaved lasers at ~12.7 Hz each
