# The perception pipeline (fusion.Pipeline, drow-run): lasers -> detector -> one tracker in odom.
# Defaults of fusion/config.py equal this file.

lasers: []            # empty: every LaserScan topic of the log, each mount from its /tf_static
                      # or give them: - {topic: /front_scan, mount: [0.3, 0.0, 0.0]}  (x, y m; yaw rad, in the base frame)
                      #   optional per laser: mask_deg: [[130, 135]]  beam angles (deg, laser frame) seeing only the robot itself
footprint: []         # the robot's outline in the base frame, [[x, y], ...] m (>= 3 vertices): returns inside it are the robot's own body
deskew: true          # moving robot: each detection goes to odom with the base pose at its own beam's time (time_increment)
base_frame: null      # robot base in /tf; null: base_link or base_footprint, whichever the log has
odometry:
  source: auto        # auto | odometry (nav_msgs/Odometry) | tf (odom -> base) | stationary (odom = base)
  topic: null         # the Odometry topic; null: the log's only one
  odom_frame: odom    # the fixed frame of the tracks
  tolerance_s: 0.1    # a scan this close outside the odometry received so far takes its end pose
  max_gap_s: 0.5      # odometry silent longer than this around a scan: the scan is dropped and counted
  max_jump_m: 1.0     # odometry moving more between two messages is a jump: tracks and histories reset
  max_turn_deg: 45.0  # ... or turning more
model: null           # detector checkpoint; null: the shipped default
precision: auto       # detector arithmetic: auto = bfloat16 on CPUs with AMX (~3x faster network, scores within ~1e-3), else float32
tracker_config: null  # tracker YAML; null: config/tracker.yaml
object_radius_m: {wheelchair: 0.6, walker: 0.4, person: 0.3}  # size published per track (its class's)
reorder_window_s: 0.1 # hold scans this long so interleaved lasers reach the tracker in stamp order
static_structure:     # detections standing on structure that stayed put (walls, wall ends, door frames, furniture) start no tracks
  enabled: true       # (fusion/static_structure.py; measured on the simulator and the real logs: README)
  window_s: 8.0       # views (a laser's earlier scans) older than this are forgotten (s)
  view_step_s: 0.25   # a laser's scan becomes a view at most this often (s)
  min_views: 8        # static: at least this many views saw the detection's own returns ...
  min_span_s: 3.0     # ... spanning at least this long (s; a person who just stopped is no structure yet) ...
  min_share: 0.8      # ... and had a return at the same place in at least this share of them
  support_radius_m: 0.35  # a detection's own returns: the current scan's within this of it (m)
  match_m: 0.1        # a view's return this close (plus its beam spacing there) occupies the place (m)
  occlusion_margin_m: 0.2  # a view whose beam ended this much nearer did not see the place (m)
  keep_near_track_m: 0.5   # a static detection this close to a published track's predicted position still updates it (m)
