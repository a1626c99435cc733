"""servo_driver whose main thread gets stuck for good once a file appears: a deadlock in a
native call, as seen once under load. Run as a script with servo_driver's arguments plus
--stuck-file PATH first; for the emergency-stop test."""

import sys
import threading
from pathlib import Path

from swimmer_driver.nodes import servo_driver
from swimmer_model.ros.node_main import run

CHECK_PERIOD = 0.05  # [s]


class StuckServoDriver(servo_driver.ServoDriver):
    def __init__(self) -> None:
        super().__init__()
        self.create_timer(CHECK_PERIOD, self.maybe_get_stuck)

    def maybe_get_stuck(self) -> None:
        if STUCK_FILE.exists():
            lock = threading.Lock()
            lock.acquire()
            lock.acquire()  # never returns: the executor, and the main thread, stop here


if __name__ == '__main__':
    STUCK_FILE = Path(sys.argv.pop(2))
    sys.argv.pop(1)
    sys.exit(
        run(
            StuckServoDriver,
            'servo_driver',
            'servo_driver, stuck on request',
            servo_driver.PARAMS,
            stop_grace=servo_driver.STOP_GRACE,
        )
    )
