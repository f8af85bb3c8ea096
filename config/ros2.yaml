# drow-node (fusion/ros_node.py): drow-node --ros-args --params-file config/ros2.yaml
# The defaults declared in fusion/ros_node.py (PARAMETERS) equal this file.
drow_node:
  ros__parameters:
    use_sim_time: false            # true: the node's clock is /clock (drow-play --clock, a simulator)
    fusion_config: ""              # pipeline YAML for the rest (footprint, deskew, object radii); "" = config/fusion.yaml
    laser_topics: ["/scan"]        # sensor_msgs/LaserScan topics, one per laser (sensor-data QoS)
    mounts_from: parameters        # parameters (laser_mounts) | tf (each scan's frame in base_frame, from /tf_static and /tf)
    laser_mounts: [0.0, 0.0, 0.0]  # x, y (m), yaw (rad) of each laser in the base frame, 3 per laser (mounts_from parameters)
    base_frame: base_link          # the robot base frame in TF (mounts_from tf, odometry_source tf)
    odometry_source: odometry      # odometry (nav_msgs/Odometry) | tf (odom_frame -> base_frame on /tf) | scan_match (laser odometry: fusion_config's odometry.scan_match.topic, else the first laser) | stationary (odom = base)
    odometry_topic: /odom          # the nav_msgs/Odometry topic
    odom_frame: odom               # the fixed frame of the tracks
    model: ""                      # detector checkpoint; "" = the shipped default
    tracker_config: ""             # tracker YAML; "" = config/tracker.yaml
    precision: auto                # detector arithmetic: auto | float32 | bfloat16
    reorder_window_s: 0.1          # hold scans this long (stamp time) so interleaved lasers reach the tracker in order
    diagnostics_period_s: 1.0      # /diagnostics period (node clock)
    heap_trim_period_s: 1.0        # give freed heap memory back to the OS at most this often (s), between scans (glibc malloc_trim); 0 = never
