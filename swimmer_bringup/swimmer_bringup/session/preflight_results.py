"""The preflight's results: each check's outcome and the results file both sides read.

    preflight:
      - {check: serial, ok: true, line: '... open, 30 frames sent', figures: {frames: 30}}
      - {check: joints, ok: null, line: 'not checked: ...', figures: {}}   # null: skipped

The preflight (swimmer_bringup.preflight) writes the file; the session runner, which runs
the preflight as a process, reads it and the recorder stores it whole in the recording's
metadata. Pure.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import yaml

ROOT_KEY = 'preflight'


@dataclass(frozen=True)
class CheckResult:
    """One check: its name, whether it passed (None: skipped), one line, and figures."""

    name: str
    ok: bool | None
    line: str
    figures: Mapping[str, float | str] = field(default_factory=dict)

    def __str__(self) -> str:
        status = {True: 'ok  ', False: 'FAIL', None: 'skip'}[self.ok]
        return f'{status} {self.name}: {self.line}'


def write_results(path: Path, results: Sequence[CheckResult]) -> None:
    """The results as YAML, written whole (a temporary file renamed into place)."""
    document = {
        ROOT_KEY: [
            {'check': r.name, 'ok': r.ok, 'line': r.line, 'figures': dict(r.figures)}
            for r in results
        ]
    }
    temporary = path.with_name(f'.{path.name}.tmp')
    temporary.write_text(yaml.safe_dump(document, sort_keys=False))
    temporary.replace(path)


def read_results(path: Path) -> list[CheckResult]:
    """The results `write_results` wrote, in order."""
    entries = yaml.safe_load(path.read_text())[ROOT_KEY]
    return [CheckResult(e['check'], e['ok'], e['line'], e['figures']) for e in entries]


def first_failure(results: Sequence[CheckResult]) -> CheckResult | None:
    """The first check that failed (skipped ones did not), if any."""
    return next((r for r in results if r.ok is False), None)
