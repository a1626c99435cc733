"""The mocap sensing path: mapping, planar fit, tracker, smoothing, NatNet input. Pure."""
