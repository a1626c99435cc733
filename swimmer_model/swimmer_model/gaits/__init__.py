"""Gait families (joint-angle trajectories) and the gait schedule. Pure."""
