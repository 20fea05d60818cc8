"""The train-run simulator: kinematics, sensors and faults of a train, written as rosbag2 bags."""
