"""SIGINT, SIGTERM and SIGHUP delivered to a callback on a thread of their own. Pure: no rclpy.

A signal handler must not set a threading.Event (nor take any lock): Event.set holds the
event's lock while it notifies, and a second signal arriving just then runs the handler
again in the same thread, which waits for that lock forever. That deadlocked processes of
the stack that got two stop signals at once (the session runner's and the kernel's on the
runner's death). Here the Python-level handlers do nothing; Python's C-level handler writes
each signal's number to a wakeup pipe, whichever thread the kernel interrupted, and a
watcher thread reads it and calls the callback. So a signal is seen even when the main
thread is stuck in a native call.
"""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Callable

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
Callback = Callable[[signal.Signals], None]

_callback: list[
    Callback
] = []  # the one in force (a list: set by the main thread, read by the watcher)


def on_stop_signal(callback: Callback) -> None:
    """From now on call callback(signal) on the watcher thread for every stop signal,
    instead of any earlier callback. Call from the main thread (Python's rule for handlers)."""
    first = not _callback
    _callback[:] = [callback]
    if not first:
        return
    read, write = os.pipe()
    os.set_blocking(write, False)  # the C-level handler must never block
    for sig in STOP_SIGNALS:
        signal.signal(sig, _nothing)
    signal.set_wakeup_fd(write, warn_on_full_buffer=False)
    threading.Thread(target=_watch, args=(read,), name='stop-signals', daemon=True).start()


def _nothing(_signum: int, _frame: object) -> None:
    """The Python-level handler: the wakeup pipe carries the signal."""


def _watch(read: int) -> None:
    while True:
        number = os.read(read, 1)[0]
        if number in STOP_SIGNALS:
            _callback[0](signal.Signals(number))
