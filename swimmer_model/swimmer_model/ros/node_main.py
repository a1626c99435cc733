"""The main() of every node of the stack: --help, init, spin, and a clean shutdown.

SIGINT, SIGTERM and SIGHUP only set a flag; the spin loop sees it within SPIN_PERIOD and leaves
cleanly. (rclpy's own handlers shut the context down under a callback that is still
taking a message, which then raises out of spin with a traceback.) The node's
``shutdown()`` hook runs while the context is still up, so a driver can send its neutral
frames, a node can publish its last messages, and a recorder can close its file.

The signals come through stop_signals (a watcher thread, never a lock in a handler), so
they are seen even when the main thread is stuck in a native call. If the process has not
ended `stop_grace` after the first signal (later ones change nothing), that thread runs the
node's ``emergency_stop()`` hook, if it has one (a driver's neutral frames, without ROS),
says so in one line and exits 1.
"""

import argparse
import contextlib
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args

from swimmer_model.ros.fast_exit import exit_now
from swimmer_model.ros.params import ParamSpec, help_text
from swimmer_model.ros.stop_signals import on_stop_signal
from swimmer_model.supervisor_lines import error_line, ready_line

SPIN_PERIOD = 0.1  # [s] longest wait in the spin loop before the stop flag is looked at
STOP_GRACE = 10.0  # [s] from the first stop signal to a forced exit, by default


class NodeStartError(RuntimeError):
    """A node cannot start (bad config file, port in use): reported in one line, exit 1."""


class NodeFailed(RuntimeError):
    """Raised from a callback when the node cannot go on (disk full): one line, the node's
    shutdown hook, exit 1."""


def run(
    make_node: Callable[[], Node],
    prog: str,
    description: str,
    params: tuple[ParamSpec, ...] = (),
    argv: Sequence[str] | None = None,
    threads: int = 1,
    stop_grace: float = STOP_GRACE,
) -> int:
    """Parse --help, then spin the node made by make_node until a signal or the node ends
    its context; return the exit code. A process still running stop_grace [s] after a stop
    signal is ended by the signal thread."""
    argv = list(sys.argv if argv is None else argv)
    parser = argparse.ArgumentParser(
        prog=prog,
        description=help_text(description, params),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.parse_args(remove_ros_args(argv)[1:])
    stop = threading.Event()
    started: list[Node] = []  # the node, for the signal thread's last resort

    def stopping(sig: signal.Signals) -> None:  # on the watcher thread
        if not stop.is_set():  # later signals change nothing
            stop.set()
            threading.Thread(
                target=_last_resort, args=(prog, sig, started, stop_grace), daemon=True
            ).start()

    on_stop_signal(stopping)
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    code = 0
    try:
        node = make_node()
        started.append(node)
        print(ready_line(prog), flush=True)  # the session runner starts the next node now
        executor = MultiThreadedExecutor(threads) if threads > 1 else SingleThreadedExecutor()
        executor.add_node(node)
        while not stop.is_set() and node.context.ok():
            executor.spin_once(timeout_sec=SPIN_PERIOD)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (NodeStartError, NodeFailed, ParameterException) as error:  # e.g. a parameter
        print(error_line(prog, error), file=sys.stderr, flush=True)  # a full disk
        code = 1
    finally:
        if node is not None:
            shutdown = getattr(node, 'shutdown', None)
            if shutdown is not None:
                # Its report lines may find no reader: the supervisor died (a killed runner).
                with contextlib.suppress(BrokenPipeError):
                    shutdown()
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def _last_resort(prog: str, sig: signal.Signals, started: list[Node], grace: float) -> None:
    """A process still running `grace` [s] after the stop signal: the node's emergency_stop()
    hook, one line, exit 1."""
    time.sleep(grace)
    why = f'still running {grace:g} s after {sig.name}'
    emergency = getattr(started[0], 'emergency_stop', None) if started else None
    if emergency is not None:
        try:
            emergency()
        except Exception as error:  # the exit below must happen whatever the hook does
            why += f'; emergency stop failed: {type(error).__name__}: {error}'
    print(f'{prog}: forced exit ({why})', file=sys.stderr, flush=True)
    exit_now(1)
