# The perception pipeline (fusion.Pipeline, drow-run): lasers -> detector -> one tracker in odom.
# Defaults of fusion/config.py equal this file.

lasers: []            # empty: every LaserScan topic of the log, each mount from its /tf_static
                      # or give them: - {topic: /front_scan, mount: [0.3, 0.0, 0.0]}  (x, y m; yaw rad, in the base frame)
                      #   optional per laser: mask_deg: [[130, 135]]  beam angles (deg, laser frame) seeing only the robot itself
footprint: []         # the robot's outline in the base frame, [[x, y], ...] m (>= 3 vertices): returns inside it are the robot's own body
deskew: true          # moving robot: each detection goes to odom with the base pose at its own beam's time (time_increment)
base_frame: null      # robot base in /tf; null: base_link or base_footprint, whichever the log has
odometry:
  source: auto        # auto | odometry (nav_msgs/Odometry) | tf (odom -> base) | scan_match (laser odometry) | stationary (odom = base)
  topic: null         # the Odometry topic; null: the log's only one
  odom_frame: odom    # the fixed frame of the tracks
  tolerance_s: 0.1    # a scan this close outside the odometry received so far takes its end pose
  max_gap_s: 0.5      # odometry silent longer than this around a scan: the scan is dropped and counted
  max_jump_m: 1.0     # odometry moving more between two messages is a jump: tracks and histories reset
  max_turn_deg: 45.0  # ... or turning more
  scan_match:         # source scan_match (fusion/scan_odometry.py): each scan of one laser matched by ICP onto a recent one
    topic: null       # the laser whose scans give the motion; null: the first of lasers (none listed: the log's only LaserScan topic)
    min_range_m: 0.1  # returns outside [min_range_m, max_range_m] are not matched
    max_range_m: 15.0
    min_points: 40    # a scan with fewer returns in range gives no pose (counted, never guessed)
    keyframe_m: 0.3   # a scan becomes the new reference once the laser moved this far from the last ...
    keyframe_deg: 10.0  # ... or turned this far (a standing robot keeps its first: no drift)
    gates_m: [0.5, 0.3, 0.15, 0.08]  # ICP correspondence gates (m, shrinking), from the constant-velocity prediction
    inlier_m: 0.1             # refuse a match with fewer of the scan's returns within inlier_m of the reference's ...
    min_inlier_fraction: 0.5  # ... than this share
    min_constraint: 0.02      # refuse a match fixed in one direction only (a featureless corridor)
    max_speed_mps: 3.0        # refuse a match implying a faster motion ...
    max_turn_rate_dps: 180.0  # ... or turn since the last scan
    restart_after: 5  # after this many refusals in a row, restart from the current scan (the tracks are reset)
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
  no_return_sees_through: false  # false: a view whose beam read no return there says nothing about the place (true: it saw it free)
  keep_near_track_m: 0.5   # a static detection this close to a published track's predicted position still updates it (m)
