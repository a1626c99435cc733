"""The perfect-fluid physics: geometry, kinematics, connection, net motion. Pure."""
