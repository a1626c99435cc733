"""The lines a node prints for its supervisor: once it is constructed, when its state
changes (a status event: the gait started or ended, what a recording lost), and when it fails.

In a module of its own, free of rclpy, so the session runner (which must not import rclpy)
and the nodes share the one definition. Printed and flushed on stdout, never logged: the
format is this protocol's, not the logger's.
"""

from collections.abc import Callable, Iterable

READY = 'ready'
ERROR = 'error'
SERVING = 'serving'
STATUS = 'status'
GAIT_STARTED = 'gait_started'  # the gait generator, value: the gait id
GAIT_ENDED = 'gait_ended'  # the gait generator, value: the gait id that ended
DROPPED = 'dropped'  # the recorder at its shutdown, value: messages lost over every topic
RECORDING = 'recording'  # the recorder, value: a topic it joined
GOAL_REACHED = 'goal_reached'  # the steering node, value: its decision ('return: done')


def ready_line(prog: str) -> str:
    """What node_main prints for the node `prog`: 'servo_driver: ready'."""
    return f'{prog}: {READY}'


def serving_line(prog: str, url: str) -> str:
    """What a node prints, before it is ready, to say where it serves: 'x: serving ws://...'."""
    return f'{prog}: {SERVING} {url}'


def error_line(prog: str, error: object) -> str:
    """What node_main prints when the node cannot start or go on: 'recorder: error: ...'."""
    return f'{prog}: {ERROR}: {error}'


def error_of(prog: str, lines: list[str]) -> str | None:
    """The last error line `prog` printed, without its prefix; None if it printed none."""
    prefix = f'{prog}: {ERROR}: '
    found = [line.strip()[len(prefix) :] for line in lines if line.startswith(prefix)]
    return found[-1] if found else None


def status_line(prog: str, event: str, value: object) -> str:
    """What `prog` prints when its state changes: 'gait_generator: status gait_started x/1'."""
    return f'{prog}: {STATUS} {event} {value}'


def status_printer(prog: str) -> Callable[[str, object], None]:
    """What a node hands its core to say its status events: printed on stdout and flushed."""
    return lambda event, value: print(status_line(prog, event, value), flush=True)


def status_of(prog: str, line: str) -> tuple[str, str] | None:
    """(event, value) of a status line of `prog`; None for any other line."""
    prefix = f'{prog}: {STATUS} '
    if not line.startswith(prefix):
        return None
    event, _, value = line[len(prefix) :].strip().partition(' ')
    return event, value


def statuses(prog: str, lines: Iterable[str], event: str) -> list[str]:
    """The values of every `event` status line `prog` printed, in order."""
    found = (status_of(prog, line) for line in lines)
    return [value for e, value in filter(None, found) if e == event]
