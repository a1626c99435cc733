"""The recording library: MCAP files of the ros2 profile written, read, repaired, exported as
CSV or pandas tables, with their ROS 2 message schemas. Pure."""
