# The perception pipeline for ../shared/realdata/leigh_empty_room.mcap: a standing robot with
# three lasers (/left_scan, /rear_scan, /right_scan) and no /tf: neither mounts nor odometry.
# The left laser is taken as the base (a standing robot's tracks are then in a fixed frame);
# the other two mounts are its neighbours' poses in its frame, estimated from the log by scan
# matching of the room's walls:
#   drow-mount ../shared/realdata/leigh_empty_room.mcap --reference /left_scan --laser /right_scan
#     x -0.3193 m, y -0.3606 m, yaw -87.28 deg: RMS 0.033 m, 47 % inliers, 60 pairs,
#     std over pairs 1.5 cm / 1.6 cm / 0.6 deg
#   drow-mount ../shared/realdata/leigh_empty_room.mcap --reference /left_scan --laser /rear_scan
#     x -0.9231 m, y 0.5537 m, yaw 134.65 deg: RMS 0.042 m, 20 % inliers, 60 pairs,
#     std over pairs 7 cm / 5 cm / 1.3 deg (a smaller overlap: the weaker estimate)
# The room holds nobody, but the robot MOVES through it from about its 22nd scan (most walls
# shift by metres; measured with the pipeline's standing check, which warns
# moving_while_stationary for 816 of the 1,304 scans), and the log has no odometry: the
# detections in each laser's frame are right, the tracks of this stationary config are not
# (static walls seen from a moving robot look like moving objects). Use it for the detections
# and the lasers' geometry; a track-level false-positive check needs odometry this log lacks.
# Keep this file out of training and tuning.
#
# Each laser sees the robot's own body at the ends of its fan (returns 0.12-0.53 m away that never
# move while the walls do); the masks below are what `drow-self-mask` finds in this log:
#   drow-self-mask ../shared/realdata/leigh_empty_room.mcap
#     /left_scan 14 beams, /rear_scan 47, /right_scan 18 (2.5 / 8.1 / 2.8 % of their returns)
# On /rear_scan that body was a third of the detector's false persons (0.77 of 2.46 per scan).
#
#   drow-run ../shared/realdata/leigh_empty_room.mcap --out out/empty.mcap \
#            --config config/fusion_empty_room.yaml --plot out/empty.png

lasers:
  - {topic: /left_scan, mount: [0.0, 0.0, 0.0], mask_deg: [[-135.176, -130.254]]}
  - {topic: /right_scan, mount: [-0.3193, -0.3606, -1.523340],
     mask_deg: [[-135.176, -131.309], [132.363, 134.824]]}
  - {topic: /rear_scan, mount: [-0.9231, 0.5537, 2.350039],
     mask_deg: [[-135.176, -125.684], [127.793, 134.824]]}
odometry:
  source: stationary
