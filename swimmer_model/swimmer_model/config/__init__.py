"""Configuration files: YAML reading and the robot description. Pure."""
