"""The rclpy nodes: thin ROS plumbing around the core objects (the only part importing rclpy)."""
