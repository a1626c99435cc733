"""Leave a process at once once it has closed everything: no interpreter teardown.

Tearing down numpy, scipy and the DDS libraries takes about a second on a loaded machine;
a session that stops (or a robot whose runner died) should not wait for it. Every file and
port is closed by then, so only the stdio buffers need flushing (Python's and C's, where
the ROS loggers write). Pure: no rclpy.
"""

import contextlib
import ctypes
import os
import sys


def exit_now(code: int) -> None:
    """Flush stdout and stderr (Python and C), then end the process with `code`."""
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):  # a closed terminal: nothing to keep
            stream.flush()
    ctypes.CDLL(None).fflush(None)
    os._exit(code)
