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

from swimmer_model.analysis.report_text import SYMBOLS, header_text, summary_rows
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


def page(s: dict, figures: list[tuple[str, bytes]]) -> str:
    """index.html, one file: the run header, the numbers (a table), the figures (plots only,
    embedded as data URIs: `figures` as (description, PNG bytes)) and the symbols, each once."""
    images = ''.join(
        f'<img alt="{html.escape(alt)}" style="max-width:100%" '
        f'src="data:image/png;base64,{base64.b64encode(data).decode("ascii")}">'
        for alt, data in figures
    )
    return (
        '<!doctype html><meta charset="utf-8"><title>swimmer run report</title>'
        '<style>body{font-family:sans-serif;max-width:1100px;margin:auto}'
        'pre{background:#f4f4f4;padding:8px}td,th{padding:2px 8px;vertical-align:top}'
        'th{text-align:left;font-weight:normal;white-space:nowrap}</style>'
        f'<h1>Run report</h1><pre>{html.escape(header_text(s))}</pre>'
        f'<h2>Numbers</h2><table>{_rows(summary_rows(s))}</table>'
        f'<h2>Figures</h2>{images}'
        f'<h2>Symbols</h2><table>{_rows(SYMBOLS)}</table>'
        '<p>Beside this page: cycles.csv (every cycle), summary.json (these numbers) and '
        'report.png (this report on one image).</p>'
    )


def _rows(pairs) -> str:
    return ''.join(
        f'<tr><th>{html.escape(name)}</th><td>{html.escape(value)}</td></tr>'
        for name, value in pairs
    )
