"""The rclpy layer: the predictor node, QoS profiles and the real-time bag player."""
