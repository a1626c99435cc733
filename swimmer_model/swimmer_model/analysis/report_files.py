"""The report's files: cycles.csv (every cycle, a unit in every column name, times in seconds
from the session start), summary.json (the summary without NaN) and index.html (one page,
the images embedded)."""

from __future__ import annotations

import base64
import csv
import html
import json
import math
from pathlib import Path

from swimmer_model.analysis.report_text import SYMBOLS, header_text, summary_text
from swimmer_model.analysis.run_analysis import Analysis, json_ready

CSV_COLUMNS = (
    ('cycle [index]', lambda c, a, o: c.index),
    ('gait_id [text]', lambda c, a, o: c.gait_id),
    ('usable [bool]', lambda c, a, o: int(c.usable)),
    ('excluded [text]', lambda c, a, o: c.quality.excluded),
    ('start [s]', lambda c, a, o: c.start - o),
    ('end [s]', lambda c, a, o: c.end - o),
    ('samples_expected [count]', lambda c, a, o: c.quality.expected),
    ('samples_received [count]', lambda c, a, o: c.quality.received),
    ('samples_invalid [count]', lambda c, a, o: c.quality.invalid),
    ('samples_lost [count]', lambda c, a, o: c.quality.lost),
    ('longest_gap [s]', lambda c, a, o: c.quality.longest_gap),
    ('measured_dx [m]', lambda c, a, o: c.measured[0]),
    ('measured_dy [m]', lambda c, a, o: c.measured[1]),
    ('measured_dyaw [rad]', lambda c, a, o: c.measured[2]),
    ('delta1_dx [m]', lambda c, a, o: a.delta1.get(c.position, (math.nan,) * 3)[0]),
    ('delta1_dy [m]', lambda c, a, o: a.delta1.get(c.position, (math.nan,) * 3)[1]),
    ('delta1_dyaw [rad]', lambda c, a, o: a.delta1.get(c.position, (math.nan,) * 3)[2]),
    ('fitted_dx [m]', lambda c, a, o: a.fitted.get(c.position, (math.nan,) * 3)[0]),
    ('fitted_dy [m]', lambda c, a, o: a.fitted.get(c.position, (math.nan,) * 3)[1]),
    ('fitted_dyaw [rad]', lambda c, a, o: a.fitted.get(c.position, (math.nan,) * 3)[2]),
)


def write_csv(analysis: Analysis, origin: float, path: Path) -> None:
    """cycles.csv: one row per cycle, usable or not; times from `origin` [s]."""
    with open(path, 'w', newline='') as f:
        writer = csv.writer(f)
        writer.writerow(name for name, _ in CSV_COLUMNS)
        for c in analysis.cycles:
            writer.writerow(_cell(get(c, analysis, origin)) for _, get in CSV_COLUMNS)


def _cell(value):
    if isinstance(value, float):
        return '' if math.isnan(value) else repr(float(value))
    return value


def write_summary(summary: dict, path: Path) -> None:
    """summary.json: unknown values null."""
    path.write_text(json.dumps(json_ready(summary), indent=2, allow_nan=False))


def page(s: dict, image: bytes) -> str:
    """One file: the numbers, the symbols and the figure embedded as a data URI."""
    data = base64.b64encode(image).decode('ascii')
    rows = ''.join(
        f'<tr><td>{html.escape(name)}</td><td>{html.escape(meaning)}</td></tr>'
        for name, meaning in SYMBOLS
    )
    return (
        '<!doctype html><meta charset="utf-8"><title>swimmer run report</title>'
        '<style>body{font-family:sans-serif;max-width:1100px;margin:auto}'
        'pre{background:#f4f4f4;padding:8px}td{padding:2px 8px;vertical-align:top}</style>'
        f'<h1>Run report</h1><pre>{html.escape(header_text(s))}</pre>'
        f'<pre>{html.escape(summary_text(s))}</pre>'
        f'<img alt="run report figure" style="max-width:100%" src="data:image/png;base64,{data}">'
        f'<h2>Symbols</h2><table>{rows}</table>'
        '<p>Beside this page: cycles.csv (every cycle) and summary.json (these numbers).</p>'
    )
