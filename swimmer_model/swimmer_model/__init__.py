"""swimmer_model: the perfect-fluid model of planar multi-link swimmers (no ROS).

geometry (Swimmer, Link), kinematics, connection (A(theta)), gaits, spectral and batch (net
motion per period), simulate (trajectories, sampled histories, PoseIntegrator),
asymptotics (small-amplitude coefficients), feasibility, optimize, sweep, plots, reproduce,
cli (`python -m swimmer_model`). Physics and conventions: swimmer_model/doc/model.md.
"""
