"""Session descriptions and the session runner. Pure (runs processes, no rclpy)."""
