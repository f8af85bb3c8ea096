"""DROW detector: wheelchairs, walkers and persons in single 2D laser scans.

Also home of the data model every other package builds on: the `Scan` value and the
readers/writers of the DROW dataset layout and ROS 2 MCAP logs (``drow_detect.data``).
"""

from drow_detect.scan import Scan

__all__ = ["Scan"]
