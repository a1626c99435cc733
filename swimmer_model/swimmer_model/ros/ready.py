"""The line a node prints once it is constructed, so a supervisor knows it is up.

In a module of its own, free of rclpy, so the session runner (which must not import rclpy)
and node_main share the one definition.
"""

READY = 'ready'


def ready_line(prog: str) -> str:
    """What node_main prints for the node `prog`: 'servo_driver: ready'."""
    return f'{prog}: {READY}'
