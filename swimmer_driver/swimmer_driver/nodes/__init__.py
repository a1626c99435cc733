"""ROS nodes of the driver package: servo_driver and mocap_bridge. rclpy allowed."""
