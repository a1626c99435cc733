"""Simulated hardware behind the real protocols: RF module, DSM receiver and servos (no ROS)."""
