"""fst_ros: wheel-rail contact force over discontinuous floating-slab track.

The physics core (:mod:`fst_ros.track`, :mod:`fst_ros.vehicle`) is plain numpy/scipy and never
imports ROS; :mod:`fst_ros.ros` is the thin rclpy layer on top of it.
"""

__version__ = '0.1.0'
