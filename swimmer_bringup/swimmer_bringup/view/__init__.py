"""Viewing a session: the swimmer's frames for TF, and the Foxglove live bridge. No rclpy."""
