"""The thin ROS 2 layer of fst_ros: rclpy node, rosbag2 MCAP logging and replay."""
