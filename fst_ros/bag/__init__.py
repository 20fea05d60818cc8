"""rosbag2 bags in MCAP format, as ROS 2 Jazzy writes them (no rclpy needed to read or write)."""
