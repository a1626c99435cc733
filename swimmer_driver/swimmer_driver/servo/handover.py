"""Hand items from a time-critical thread to a callback on a thread of its own.

The frame pump's thread writes frames and nothing else: what is done with each frame
written (the servo driver publishes it over DDS, which can block for tens of ms) runs
here, on the handover's thread. `put` never blocks; the items reach the sink in order.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable
from typing import Generic, TypeVar

Item = TypeVar('Item')
_END = object()


class Handover(Generic[Item]):
    """`put(item)` from any thread; `sink(item)` on the handover's thread, in order.

    `start()` starts the thread; `stop(timeout)` lets it hand over everything put before,
    then ends it (waiting at most `timeout` [s]). A sink's exception goes to `report` (one
    line) and the next items are handed over still.
    """

    def __init__(
        self,
        sink: Callable[[Item], None],
        *,
        name: str = 'handover',
        report: Callable[[str], None] = lambda _: None,
    ) -> None:
        self.sink = sink
        self.report = report
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    def put(self, item: Item) -> None:
        self._queue.put(item)

    def start(self) -> None:
        self._thread.start()

    def stop(self, timeout: float | None = None) -> None:
        """Hand over what was put, then end the thread (at most `timeout` [s])."""
        if self._thread.is_alive():
            self._queue.put(_END)
            self._thread.join(timeout)

    def _run(self) -> None:
        while (item := self._queue.get()) is not _END:
            try:
                self.sink(item)
            except Exception as error:  # one sink failure must not stop the others
                self.report(f'{self._thread.name}: {error!r}')
