"""fst_ros: wheel-rail contact force over discontinuous floating-slab track.

Layers, each importing only those below it (asserted by ``tests/test_layering.py``):

- physics, plain numpy/scipy: :mod:`fst_ros.track` (receptances, layout),
  :mod:`fst_ros.vehicle` (half vehicle, tables, online solver), :mod:`fst_ros.roughness`
  (rail roughness), :mod:`fst_ros.invert` (the force on the tunnel invert, insertion loss),
  :mod:`fst_ros.design` (design sweeps over track parameters: DMF, invert force, insertion
  loss), :mod:`fst_ros.timedomain` (independent finite-element check), with
  :mod:`fst_ros.compute` (the executor seam of every heavy build: local pool or Dask,
  resumable shards), :mod:`fst_ros.paramset`, :mod:`fst_ros.outputs` and
  :mod:`fst_ros.blas` (one BLAS thread around the small dense products);
- messages and storage, no rclpy: :mod:`fst_ros.msgs` (topic table, CDR codec),
  :mod:`fst_ros.bag` (rosbag2 MCAP bags);
- :mod:`fst_ros.predict` (the engine the node and the offline replay share) and
  :mod:`fst_ros.sim` (the train-run simulator that writes the bundled bags);
- :mod:`fst_ros.ros`: the only package that imports rclpy (node, QoS, real-time player);
- :mod:`fst_ros.cli`: every command-line entry point.
"""

__version__ = '0.1.0'


class FstRosWarning(UserWarning):
    """Base class of the warnings fst_ros issues (filter them with this category)."""


class ConvergenceWarning(FstRosWarning, RuntimeWarning):
    """An iterative solve stopped at its limit without reaching its tolerance; the result
    is returned and records it (e.g. ``TrainSolution.converged``)."""
