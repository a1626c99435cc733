"""The report's plots of cycles: one cycle's base-link motion and joint angles, and the
net dx of every cycle, measured against the model at delta = 1 and at the fitted delta."""

from __future__ import annotations

import math

import numpy as np

from swimmer_model.analysis import palette
from swimmer_model.analysis.cycles import Cycle, predicted_poses
from swimmer_model.analysis.report_text import joint_text
from swimmer_model.analysis.run import Run
from swimmer_model.analysis.run_analysis import Analysis
from swimmer_model.physics import se2


def plot_cycle(axes, run: Run, cycle: Cycle, delta: float) -> None:
    """x, y, yaw over one cycle in its starting body frame: measured, delta = 1, fitted."""
    states = run.states
    inside = (states.t >= cycle.start) & (states.t <= cycle.end) & states.valid
    measured = se2.compose(se2.inverse(cycle.start_pose), states.pose[inside])
    measured[:, 2] = np.unwrap(measured[:, 2])
    curves = [('measured', states.t[inside], measured, palette.MEASURED, 2.0)]
    for label, d, style in (
        ('model, delta = 1', 1.0, palette.DELTA_ONE),
        (f'model, fitted delta = {delta:.3g}', delta, palette.FITTED),
    ):
        [(t, pose)] = predicted_poses(run.swimmer.with_delta(d), [cycle.path])
        curves.append((label, t, pose, style, 1.5))
    names = ('x [mm]', 'y [mm]', 'yaw [deg]')
    for k, (ax, name) in enumerate(zip(axes, names, strict=True)):
        scale = 180 / math.pi if k == 2 else 1e3
        for label, t, pose, style, width in curves:
            ax.plot(
                t - cycle.start, pose[:, k] * scale, lw=width, label=label, **palette.line(style)
            )
        ax.set_xlabel('time in cycle [s]')
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[1].set_title(
        f'cycle {cycle.index}: base link in its body frame at the cycle start', fontsize=10
    )


def plot_joints(ax, run: Run, cycle: Cycle, joints: list[dict]) -> None:
    """Commanded against measured joint angles over one cycle; `joints` (summary.json's)
    written in a box, when given."""
    states, cmd = run.states, run.commands
    inside = (states.t >= cycle.start) & (states.t <= cycle.end) & states.valid
    commanded = (cmd.t >= cycle.start) & (cmd.t <= cycle.end)
    shades = ('#000000', '#0072B2', '#D55E00', '#CC79A7', '#009E73', '#E69F00')
    for j in range(run.swimmer.n_joints):
        colour = shades[j % len(shades)]
        name = run.joint_name(j)
        ax.plot(
            states.t[inside] - cycle.start,
            np.degrees(states.theta[inside, j]),
            color=colour,
            lw=1.8,
            label=f'{name} measured',
        )
        if commanded.any():
            ax.plot(
                cmd.t[commanded] - cycle.start,
                np.degrees(cmd.position[commanded, j]),
                color=colour,
                lw=1.2,
                linestyle=':',
                label=f'{name} commanded',
            )
    text = '\n'.join(f'{j["joint"]}: {joint_text(j)}' for j in joints)
    if text:
        ax.text(
            0.02,
            0.03,
            text,
            transform=ax.transAxes,
            fontsize=8,
            va='bottom',
            bbox={'facecolor': 'white', 'alpha': 0.8, 'edgecolor': 'none'},
        )
    ax.set_xlabel('time in cycle [s]')
    ax.set_ylabel('joint angle [deg]')
    ax.set_title(
        f'joints, cycle {cycle.index}: measured (solid) and commanded (dotted)', fontsize=10
    )
    ax.legend(fontsize=7, ncol=2, loc='upper right')
    ax.grid(alpha=0.3)


def plot_cycles(ax, analysis: Analysis) -> None:
    """Per-cycle dx: measured and the model at the fitted delta (left axis), the model at
    delta = 1 (right axis, ten times larger); excluded cycles grey crosses with the reason."""
    usable = analysis.usable
    delta = analysis.delta
    index = np.array([c.index for c in usable])
    ax.plot(
        index,
        [c.measured[0] * 1e3 for c in usable],
        ms=6,
        label='measured',
        **palette.points(palette.MEASURED),
    )
    ax.plot(
        index + 0.2,
        [analysis.fitted[c.position][0] * 1e3 for c in usable],
        ms=6,
        label=f'model, fitted delta = {delta:.3g}',
        **palette.points(palette.FITTED),
    )
    excluded = [c for c in analysis.cycles if not c.usable and math.isfinite(c.measured[0])]
    if excluded:
        ax.plot(
            [c.index for c in excluded],
            [c.measured[0] * 1e3 for c in excluded],
            ms=7,
            label='measured, excluded',
            **palette.points(palette.EXCLUDED),
        )
        for c in excluded:
            ax.annotate(
                c.quality.excluded,
                (c.index, c.measured[0] * 1e3),
                fontsize=7,
                rotation=90,
                color=palette.EXCLUDED['color'],
                textcoords='offset points',
                xytext=(0, 7),
                ha='center',
                va='bottom',
            ).set_in_layout(False)
    ax.set_xlabel('cycle')
    ax.set_ylabel('dx per cycle [mm]: measured, fitted')
    ax.grid(alpha=0.3)
    right = ax.twinx()
    right.plot(
        index - 0.2,
        [analysis.delta1[c.position][0] * 1e3 for c in usable],
        ms=5,
        label='model, delta = 1 (right axis)',
        **palette.points(palette.DELTA_ONE, False),
    )
    right.set_ylabel('dx per cycle [mm]: delta = 1', color=palette.DELTA_ONE['color'])
    top = max(analysis.delta1[c.position][0] for c in usable) * 1e3
    right.set_ylim(0, 1.25 * max(top, 0))
    ax.set_ylim(min(0.0, ax.get_ylim()[0]), 1.25 * max(ax.get_ylim()[1], 0))
    lines = ax.get_legend_handles_labels()
    more = right.get_legend_handles_labels()
    ax.legend(lines[0] + more[0], lines[1] + more[1], fontsize=7, loc='lower center')
    ax.set_title('per cycle', fontsize=10)
