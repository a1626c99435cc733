"""The report's figures, laid out from the plots (cycle_plots, path_plots) and the text
(report_text). report.png is the whole report on one image (the run header, the plots, the
numbers and the symbols) to use on its own; the others carry plots only: cycle.png, path.png,
steering.png (a steered run) and the joints figure, which index.html shows beside its text.

Figure objects, not pyplot: no display backend, nothing global.
"""

from __future__ import annotations

import io

from matplotlib.figure import Figure

from swimmer_model.analysis.cycle_plots import plot_cycle, plot_cycles, plot_joints
from swimmer_model.analysis.path_plots import plot_path, plot_steering, plot_zoom
from swimmer_model.analysis.report_text import header_text, summary_text, symbols_text, wrap
from swimmer_model.analysis.run import Run
from swimmer_model.analysis.run_analysis import Analysis


def png(fig: Figure, dpi: int) -> bytes:
    """The figure as PNG bytes."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format='png', dpi=dpi)
    return buffer.getvalue()


def cycle_figure(run: Run, analysis: Analysis) -> Figure:
    """The representative cycle: x, y and yaw, measured and modelled."""
    fig = Figure(figsize=(12, 3.6), layout='constrained')
    plot_cycle(fig.subplots(1, 3), run, analysis.representative(), analysis.delta)
    return fig


def joints_figure(run: Run, analysis: Analysis) -> Figure:
    """The representative cycle's joint angles beside every cycle's dx (plots only: the
    ratios and lags are in the page's numbers)."""
    fig = Figure(figsize=(12, 4.2), layout='constrained')
    left, right = fig.subplots(1, 2, gridspec_kw={'width_ratios': (2, 1)})
    plot_joints(left, run, analysis.representative(), [])
    plot_cycles(right, analysis)
    return fig


def path_figure(run: Run, analysis: Analysis) -> Figure:
    """The path in the pool beside the base link at each cycle start."""
    fig = Figure(figsize=(12, 4.5), layout='constrained')
    left, right = fig.subplots(1, 2, gridspec_kw={'width_ratios': (2.2, 1)})
    plot_path(left, run)
    plot_zoom(right, run, analysis)
    return fig


def steering_figure(run: Run) -> Figure:
    """The steered course, framed on the path and its waypoints."""
    fig = Figure(figsize=(7, 7), layout='constrained')
    ax = fig.subplots()
    states = run.states
    ax.plot(states.pose[states.valid, 0], states.pose[states.valid, 1], lw=0.3, color='0.7')
    plot_steering(ax, run, zoom=True)
    return fig


def report_figure(run: Run, analysis: Analysis) -> Figure:
    """The whole report on one image: header, plots, numbers and symbols."""
    s = analysis.summary
    cycle, delta = analysis.representative(), analysis.delta
    fig = Figure(figsize=(14, 17), layout='constrained')
    grid = fig.add_gridspec(5, 3, height_ratios=(0.45, 1, 1.1, 1.1, 1.35))
    _text(fig.add_subplot(grid[0, :]), wrap(header_text(s), 110), fontsize=11, family='monospace')
    plot_cycle([fig.add_subplot(grid[1, k]) for k in range(3)], run, cycle, delta)
    plot_joints(fig.add_subplot(grid[2, :2]), run, cycle, s['joints'])
    plot_cycles(fig.add_subplot(grid[2, 2]), analysis)
    plot_path(fig.add_subplot(grid[3, :2]), run)
    plot_zoom(fig.add_subplot(grid[3, 2]), run, analysis)
    _text(fig.add_subplot(grid[4, :2]), wrap(summary_text(s), 100), family='monospace', fontsize=9)
    _text(fig.add_subplot(grid[4, 2]), 'Symbols\n' + wrap(symbols_text(), 58), fontsize=7.5)
    return fig


def _text(ax, text: str, **style) -> None:
    """Text from the top left of an empty panel, outside the layout (it may overflow)."""
    ax.axis('off')
    ax.text(0, 1, text, va='top', **style)
    ax.texts[-1].set_in_layout(False)
