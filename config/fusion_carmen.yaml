# The perception pipeline for ../shared/realdata/carmen_corridor_2008.mcap: a robot driving
# along a corridor (a 2008 CARMEN log), no people labelled. Its two LaserScan topics are one
# laser (/ROBOTLASER1 repeats /RAWLASER1 at a lower rate), in frame base_link itself (mount:
# identity); odometry from /ODOM. Every confirmed track that never moves more than 0.3 m sits
# on static structure: the tracker's false-positive check on a moving robot (issue 14).
#
#   drow-run ../shared/realdata/carmen_corridor_2008.mcap --out out/carmen.mcap \
#            --config config/fusion_carmen.yaml --jsonl out/carmen_tracks.jsonl

lasers:
  - {topic: /RAWLASER1}
odometry:
  source: odometry
  topic: /ODOM
