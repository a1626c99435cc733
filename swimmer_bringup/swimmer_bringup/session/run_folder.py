"""Run folders that are never shared: a name of its own for every run, claimed exclusively.

Two sessions started in the same second on one machine, or on two machines writing to one
shared folder, must not write into one folder: the second would find the first one's
recording and take it for its own. A run folder's name carries the time to the millisecond
and a random token; a session claims its folder by creating the claim file in it with
O_EXCL (atomic on local and network file systems), and a folder that holds anything else,
or is claimed already, is refused before anything is written. Everything in a claimed folder
is then the session's own. Pure.
"""

from __future__ import annotations

import os
import secrets
from collections.abc import Callable
from datetime import datetime
from pathlib import Path

CLAIM_FILE = 'run_id'  # holds the run id of the session that claimed the folder


class RunFolderTaken(Exception):
    """The folder belongs to another run (or holds files of no run); one line."""


def run_folder_name(
    session: str,
    now: Callable[[], datetime] = datetime.now,
    token: Callable[[], str] = lambda: secrets.token_hex(3),
) -> str:
    """'<session>-YYYYmmdd-HHMMSS-mmm-<token>': sortable by start, unique by its token."""
    at = now()
    return f'{session}-{at:%Y%m%d-%H%M%S}-{at.microsecond // 1000:03d}-{token()}'


def claim_run_folder(path: Path, run_id: str) -> None:
    """Make `path` this run's: created if need be, refused (RunFolderTaken) when another run
    claimed it or it holds anything."""
    path.mkdir(parents=True, exist_ok=True)
    try:
        fd = os.open(path / CLAIM_FILE, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    except FileExistsError:
        other = (path / CLAIM_FILE).read_text().strip()
        raise RunFolderTaken(
            f'{path}: the run folder of run {other or "?"}: a session writes only into a folder '
            'of its own (give another --run-dir)'
        ) from None
    with os.fdopen(fd, 'w') as file:
        file.write(run_id + '\n')
    others = sorted(p.name for p in path.iterdir() if p.name != CLAIM_FILE)
    if others:
        (path / CLAIM_FILE).unlink()  # ours, made just now: nothing else is touched
        raise RunFolderTaken(
            f'{path}: not empty ({", ".join(others[:3])}{", ..." if len(others) > 3 else ""}):'
            ' a session writes only into a folder of its own (give another --run-dir)'
        )
