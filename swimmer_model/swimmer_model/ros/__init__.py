"""Shared ROS node plumbing (run loop, parameters, QoS, names, stamps). rclpy allowed."""
