"""Run report from a session's recording: measured against predicted motion, and the fitted delta.

    python -m swimmer_model.analysis.report SESSION.mcap --out DIR [--robot ROBOT.yaml]

Writes into DIR: cycles.csv (every cycle, usable or not, with its quality; a unit in every
column name, times in seconds from the session start), summary.json (the run, the usable
cycles' statistics, the fit and its warnings; fields in the README), report.png (the whole
report on one image), the plot-only figures cycle.png, joints.png, path.png and steering.png
(a steered run), and index.html (self-contained: the header, the numbers and the symbols as
text, each once, and the plot-only figures embedded). Needs no ROS.

Only usable cycles (analysis.cycle_boundaries: steady full-amplitude gait; analysis.cycles:
mocap and prediction valid) enter the means and the fit; the others are listed with why.
The parts: run (the recording read into a Run), run_analysis (cycles, fit, summary),
report_text, cycle_plots and path_plots, report_figures, report_files.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from swimmer_model.analysis.report_figures import (
    cycle_figure,
    joints_figure,
    path_figure,
    png,
    report_figure,
    steering_figure,
)
from swimmer_model.analysis.report_files import page, write_csv, write_summary
from swimmer_model.analysis.report_text import summary_text
from swimmer_model.analysis.run import ReportError, Run, read_recording
from swimmer_model.analysis.run_analysis import analyse

DPI = 110  # the plot-only figures
REPORT_DPI = 90  # report.png


def write_report(run: Run, out: Path) -> dict:
    """All the report's files into out; return the summary."""
    out.mkdir(parents=True, exist_ok=True)
    analysis = analyse(run)
    write_csv(analysis, run.origin, out / 'cycles.csv')
    figures = [
        ('one cycle: base link measured and modelled', 'cycle.png', cycle_figure(run, analysis)),
        ('joints over that cycle; dx of every cycle', 'joints.png', joints_figure(run, analysis)),
        ('path in the pool; base link at each cycle start', 'path.png', path_figure(run, analysis)),
    ]
    if run.steering:
        figures.append(('the steered course', 'steering.png', steering_figure(run)))
    shown = []
    for alt, name, fig in figures:
        shown.append((alt, png(fig, DPI)))
        (out / name).write_bytes(shown[-1][1])
    (out / 'report.png').write_bytes(png(report_figure(run, analysis), REPORT_DPI))
    write_summary(analysis.summary, out / 'summary.json')
    (out / 'index.html').write_text(page(analysis.summary, shown))
    return analysis.summary


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog='python -m swimmer_model.analysis.report',
        description=__doc__.split('\n\n')[0],
    )
    parser.add_argument('mcap', type=Path, help='the session recording (file or split name)')
    parser.add_argument('--out', type=Path, required=True, help='output directory')
    parser.add_argument('--robot', type=Path, help='robot YAML if the recording has none')
    args = parser.parse_args(argv)
    try:
        summary = write_report(read_recording(args.mcap, args.robot), args.out)
    except ReportError as error:
        print(f'report: {error}', file=sys.stderr)
        return 1
    print(summary_text(summary))
    print(f'report: written to {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
