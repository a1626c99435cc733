"""ROS nodes of the bringup package: recorder and replay. rclpy allowed."""
