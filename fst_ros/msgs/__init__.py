"""The messages fst_ros reads and writes: the topic table and the CDR codec (no rclpy)."""
