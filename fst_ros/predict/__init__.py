"""The prediction engine the node and the offline replay share (input checks, online solve,
diagnostics, parameter validation, replay); no rclpy."""
