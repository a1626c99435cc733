"""Closing the loop: steering the swimmer by modulating its gait from the mocap. Pure."""
