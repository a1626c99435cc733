"""Gait families (joint-angle trajectories), their ramps, modulation and servo lead, and
the gait values shared by the gait generator, steering and the ROS interface. Pure."""
