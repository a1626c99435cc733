"""A CSV file written one flushed row at a time, that stops writing when the disk refuses.

The simulated hardware's files (the pool's truth, the wire) are written from its streaming
threads, once per frame: a full disk there must not end the frames or print a traceback per
frame. The first OSError (ENOSPC, EIO, ...) is handed to `on_error` once, the file is closed
and every later row is dropped, counted; the owner decides what the failure means for its
exit status. Pure Python.
"""

from __future__ import annotations

import contextlib
import csv
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import IO, NoReturn


def raise_error(path: Path, error: OSError) -> NoReturn:
    """The default reaction to a refused write: the error, to the writer's caller."""
    raise error


class RowFile:
    """CSV rows to `path`, each flushed (a killed process leaves every row written)."""

    def __init__(
        self,
        path: str | Path,
        header: Sequence[str],
        on_error: Callable[[Path, OSError], None] = raise_error,
        lineterminator: str = '\r\n',
        opener: Callable[[Path], IO[str]] | None = None,
    ) -> None:
        self.path = Path(path)
        self.error: OSError | None = None
        self.dropped = 0  # rows not written after the error
        self._on_error = on_error
        open_file = opener or (lambda p: open(p, 'w', newline='', encoding='utf-8'))  # noqa: SIM115
        self._file = open_file(self.path)  # closed by close(), or at the first error
        self._writer = csv.writer(self._file, lineterminator=lineterminator)
        self.write(header)

    def write(self, row: Sequence[object]) -> bool:
        """Write and flush one row; False (the row dropped) once the file has failed."""
        if self.error is not None:
            self.dropped += 1
            return False
        try:
            self._writer.writerow(row)
            self._file.flush()
        except OSError as error:
            self._fail(error)
            return False
        return True

    def _fail(self, error: OSError) -> None:
        self.error = error
        with contextlib.suppress(OSError):  # the buffered rest cannot be written either
            self._file.close()
        self._on_error(self.path, error)

    def close(self) -> None:
        if self._file.closed:
            return
        try:
            self._file.close()
        except OSError as error:
            self._fail(error)
