"""Design studies of the floating-slab track: grids of track parameters and their metrics.

- :mod:`fst_ros.design.grid`: the grid ``NAME=v1,v2,...`` / ``NAME=start:stop:n`` over the
  track parameters L, k2, m2, EI2, k1, c2 (SI units) and the designs (TrackParams) it spans;
- :mod:`fst_ros.design.point`: one design x vehicle x speed evaluated as one task
  (:func:`~fst_ros.design.point.evaluate_point`): DMF of every wheelset, the invert-force
  level and the insertion loss against direct fixation, returned as plain data.

Physics layer: numpy/scipy only, no ROS import (``fst-sweep`` in :mod:`fst_ros.cli.sweep` is
the command line).
"""
