"""Unit factors shared by the pure modules and the nodes, defined once. No imports."""

NS_PER_S = 1_000_000_000  # ROS and MCAP times are integer nanoseconds
BYTES_PER_MB = 1_000_000  # sizes given in MB are decimal megabytes
