"""ROS nodes of the model package: gait_generator and model. rclpy allowed."""
