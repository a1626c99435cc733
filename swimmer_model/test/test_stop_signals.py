"""Stop signals reach the process however many come and whatever the main thread is doing.

The pattern they replace, a handler that sets a threading.Event, deadlocks under a storm of
signals (a handler entered again while the first holds the event's lock); here a child
process waits on such an event for 2 s while this test sends it SIGTERM as fast as it can.
"""

import os
import signal
import subprocess
import sys
import textwrap
import time

CHILD = textwrap.dedent(
    """
    import threading, time
    from swimmer_model.ros.stop_signals import on_stop_signal
    stop = threading.Event()
    got = []
    main = threading.get_ident()
    def stopping(sig):
        got.append((sig.name, threading.get_ident() != main))
        stop.set()
    on_stop_signal(stopping)
    print('READY', flush=True)
    end = time.monotonic() + 2.0
    while time.monotonic() < end:  # the main thread in Event.wait, over and over
        stop.wait(0.001)
        stop.clear()
    print(len(got), got[0][0], all(off_main for _, off_main in got), flush=True)
    """
)
TRIALS = 3
STORM = 1.5  # [s]


def test_a_storm_of_signals_never_deadlocks_and_every_one_is_seen_off_the_main_thread():
    for _ in range(TRIALS):
        child = subprocess.Popen(
            [sys.executable, '-c', CHILD], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        assert child.stdout.readline().strip() == 'READY'
        sent = 0
        end = time.monotonic() + STORM
        while time.monotonic() < end:
            os.kill(child.pid, signal.SIGTERM if sent % 2 else signal.SIGINT)
            sent += 1
        out, err = child.communicate(timeout=10)  # a deadlocked child would hang here
        assert child.returncode == 0, err
        count, first, off_main = out.split()
        # Signals of one kind pending together are one delivery; many reach the callback.
        assert 10 < int(count) <= sent and first in ('SIGINT', 'SIGTERM') and off_main == 'True'
