"""The train-run simulator: kinematics, sensors and faults of a train, written as rosbag2 bags.

A run is what the train's own sensors report while it runs along the line.  numpy, PyYAML and
the package's own CDR codec and bag writer, no rclpy; SI units, stamps in int ns since the
Unix epoch.  The modules, in the order the data flows:

- :mod:`fst_ros.sim.kinematics` -- the truth: piecewise-constant-jerk motion
  (``KinematicProfile``, built phase by phase with ``ProfileBuilder``).
- :mod:`fst_ros.sim.sensors` -- tachometer and position sensor on their own clocks (noise,
  scale error, quantisation, balises) and the transport latency; the ``Sample`` messages and
  the topic and frame names.
- :mod:`fst_ros.sim.faults` -- single dropouts and injected faults (NaN, absurd speed, wrong
  frame, position jump, gap, out-of-order stamps).
- :mod:`fst_ros.sim.runs` -- ``RunSpec`` (everything that defines a bag) and ``simulate``,
  which gives a ``RunRecord``.
- :mod:`fst_ros.sim.bundled` -- the runs of ``bags/`` (``run_specs``).
- :mod:`fst_ros.sim.bagfiles` -- the bag (CDR by :mod:`fst_ros.msgs.cdr`, topics, types and
  QoS from :mod:`fst_ros.msgs.topics`), the layout and fault YAML files, ``make_bags`` and
  the bags/README.md lines.

The command line is ``fst-make-bags`` (:mod:`fst_ros.cli.make_bags`).
"""
