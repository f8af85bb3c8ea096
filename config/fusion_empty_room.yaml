# The perception pipeline for ../shared/realdata/leigh_empty_room.mcap: a robot with three
# lasers (/left_scan, /rear_scan, /right_scan) and no /tf: neither mounts nor odometry.
# The left laser is taken as the base;
# the other two mounts are its neighbours' poses in its frame, estimated from the log by scan
# matching of the room's walls:
#   drow-mount ../shared/realdata/leigh_empty_room.mcap --reference /left_scan --laser /right_scan
#     x -0.3193 m, y -0.3606 m, yaw -87.28 deg: RMS 0.033 m, 47 % inliers, 60 pairs,
#     std over pairs 1.5 cm / 1.6 cm / 0.6 deg
#   drow-mount ../shared/realdata/leigh_empty_room.mcap --reference /left_scan --laser /rear_scan
#     x -0.9231 m, y 0.5537 m, yaw 134.65 deg: RMS 0.042 m, 20 % inliers, 60 pairs,
#     std over pairs 7 cm / 5 cm / 1.3 deg (a smaller overlap: the weaker estimate)
# The room holds nobody, but the robot MOVES through it from about its 22nd scan (most walls
# shift by metres; in stationary mode the pipeline warns moving_while_stationary for 1,222 of the
# 1,304 scans), and the log has no odometry. So the motion comes from the left laser's own scans
# (odometry.source scan_match, fusion/scan_odometry.py: every scan matched by ICP onto a recent
# one; all 434 matches accepted, 125 keyframes, `python benchmarks/scan_odometry.py`), and the
# tracks are in a fixed odom frame: a track-level false-positive check on a moving robot
# (every track is false; `drow-eval static-tracks --tracks TRACKS.jsonl` counts them). Measured
# with the command below and the shipped models: 135 confirmed tracks in 58 s (140 per minute),
# 10.2 reported per update, 1,925 detections withheld as static structure; stationary with the
# earlier no-return rule (README): 210 (218 per minute), 12.4 per update, the static-structure
# test blind (16 withheld).
# Keep this file out of training and tuning.
#
# Each laser sees the robot's own body at the ends of its fan (returns 0.12-0.53 m away that never
# move while the walls do); the masks below are what `drow-self-mask` finds in this log:
#   drow-self-mask ../shared/realdata/leigh_empty_room.mcap
#     /left_scan 14 beams, /rear_scan 47, /right_scan 18 (2.5 / 8.1 / 2.8 % of their returns)
# On /rear_scan that body was a third of the detector's false persons (0.77 of 2.46 per scan).
#
#   drow-run ../shared/realdata/leigh_empty_room.mcap --out out/empty.mcap \
#            --config config/fusion_empty_room.yaml --jsonl out/empty.jsonl --plot out/empty.png

lasers:
  - {topic: /left_scan, mount: [0.0, 0.0, 0.0], mask_deg: [[-135.176, -130.254]]}
  - {topic: /right_scan, mount: [-0.3193, -0.3606, -1.523340],
     mask_deg: [[-135.176, -131.309], [132.363, 134.824]]}
  - {topic: /rear_scan, mount: [-0.9231, 0.5537, 2.350039],
     mask_deg: [[-135.176, -125.684], [127.793, 134.824]]}
odometry:
  source: scan_match  # /left_scan, the first laser (its self-mask applies before matching)
