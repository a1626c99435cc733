"""The lines a node prints for its supervisor: once it is constructed, and when it fails.

In a module of its own, free of rclpy, so the session runner (which must not import rclpy)
and node_main share the one definition.
"""

READY = 'ready'
ERROR = 'error'


def ready_line(prog: str) -> str:
    """What node_main prints for the node `prog`: 'servo_driver: ready'."""
    return f'{prog}: {READY}'


def error_line(prog: str, error: object) -> str:
    """What node_main prints when the node cannot start or go on: 'recorder: error: ...'."""
    return f'{prog}: {ERROR}: {error}'


def error_of(prog: str, lines: list[str]) -> str | None:
    """The last error line `prog` printed, without its prefix; None if it printed none."""
    prefix = f'{prog}: {ERROR}: '
    found = [line.strip()[len(prefix) :] for line in lines if line.startswith(prefix)]
    return found[-1] if found else None
