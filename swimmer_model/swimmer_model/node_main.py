"""The main() of every node of the stack: --help, init, spin, and a clean shutdown.

SIGINT and SIGTERM both end the spin (rclpy's own handlers), then the node's
``shutdown()`` hook runs before the context goes away, so a driver can still send its
neutral frames and a recorder can still close its file.
"""

import argparse
import sys
from collections.abc import Callable, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.utilities import remove_ros_args

from swimmer_model.node_params import ParamSpec, help_text

READY = 'ready'  # printed on stdout once the node is constructed


def run(make_node: Callable[[], Node], prog: str, description: str,
        params: tuple[ParamSpec, ...] = (), argv: Sequence[str] | None = None,
        threads: int = 1) -> int:
    """Parse --help, then spin the node made by make_node until shutdown; return the exit code."""
    argv = list(sys.argv if argv is None else argv)
    parser = argparse.ArgumentParser(
        prog=prog, description=help_text(description, params),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.parse_args(remove_ros_args(argv)[1:])
    rclpy.init(args=argv)
    node = None
    code = 0
    try:
        node = make_node()
        # The session runner starts the next node only after this line.
        print(f'{prog}: {READY}', flush=True)
        executor = MultiThreadedExecutor(threads) if threads > 1 else None
        rclpy.spin(node, executor=executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except NodeStartError as error:
        print(f'{prog}: {error}', file=sys.stderr)
        code = 1
    finally:
        if node is not None:
            shutdown = getattr(node, 'shutdown', None)
            if shutdown is not None:
                shutdown()
            node.destroy_node()
        rclpy.try_shutdown()
    return code


class NodeStartError(RuntimeError):
    """A node cannot start (bad config file, port in use): reported in one line, exit 1."""
