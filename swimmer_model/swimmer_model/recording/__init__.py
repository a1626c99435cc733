"""Reading MCAP recordings and their ROS 2 message schemas. Pure."""
