"""Data formats: the DROW dataset layout, ground truth, and ROS 2 MCAP logs."""
