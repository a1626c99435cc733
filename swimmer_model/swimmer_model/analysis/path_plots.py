"""The report's plots in the pool: the measured path with link outlines, the steering's
goals over it, and the base link at each cycle start (the net motion the sway hides)."""

from __future__ import annotations

import math

import numpy as np
from matplotlib.patches import Ellipse, Rectangle

from swimmer_model.analysis import palette
from swimmer_model.analysis.run import Run, pool_of
from swimmer_model.analysis.run_analysis import Analysis
from swimmer_model.physics import se2
from swimmer_model.physics.kinematics import link_poses

OUTLINE_PERIOD = 2.0  # [s] between drawn outlines on the path plot, for short runs
MAX_OUTLINES = 40  # outlines on the path plot at most (a long run: further apart)
MAX_PLOT_POINTS = 20_000  # points of a long path drawn (every k-th sample)


def plot_path(ax, run: Run) -> None:
    """The measured body path in the pool with link outlines every OUTLINE_PERIOD s (fewer
    on a long run)."""
    pool = pool_of(run)
    ax.add_patch(Rectangle((0, 0), pool.length, pool.width, fill=False, color='k', lw=1))
    states = run.states
    valid = np.flatnonzero(states.valid)
    shown = valid[:: max(valid.size // MAX_PLOT_POINTS, 1)]
    ax.plot(
        states.pose[shown, 0],
        states.pose[shown, 1],
        lw=1,
        label='base link',
        **palette.line(palette.MEASURED),
    )
    period = max(OUTLINE_PERIOD, (states.t[-1] - states.t[0]) / MAX_OUTLINES)
    next_outline = states.t[0]
    for i in valid:
        if states.t[i] < next_outline:
            continue
        next_outline = states.t[i] + period
        for k, pose in enumerate(
            se2.compose(states.pose[i], link_poses(run.swimmer, states.theta[i]))
        ):
            link = run.swimmer.links[k]
            ax.add_patch(
                Ellipse(
                    (pose[0], pose[1]),
                    2 * link.a,
                    2 * link.b,
                    angle=np.degrees(pose[2]),
                    fill=False,
                    color=palette.OUTLINE,
                    lw=0.6,
                )
            )
    ax.set_aspect('equal')
    ax.set_xlim(-0.05, pool.length + 0.05)
    ax.set_ylim(-0.05, pool.width + 0.05)
    ax.set_xlabel('pool x [m]')
    ax.set_ylabel('pool y [m]')
    ax.set_title(f'path in the pool, outlines every {period:.3g} s', fontsize=10)
    plot_steering(ax, run)


def plot_steering(ax, run: Run, zoom: bool = False) -> None:
    """The steering's goal at each cycle over the path: from the pose at each boundary, a
    line to the waypoint or pose aimed at (a short arrow for a heading), the waypoints as
    numbered crosses, the start as a circle; `zoom` frames the path and the targets."""
    decisions = [d for d in run.steering if not d['held']]
    if not decisions:
        return
    poses = np.array([d['pose'] for d in decisions])
    points: list[tuple[float, float]] = []
    for d in decisions:
        x, y, beta = d['pose']
        target = d['target']
        if len(target) >= 2:
            ax.plot([x, target[0]], [y, target[1]], color=palette.GOAL, lw=0.4, alpha=0.5)
            if tuple(target[:2]) not in points:
                points.append(tuple(target[:2]))
        elif len(target) == 1:
            ax.annotate(
                '',
                (x + 0.03 * math.cos(target[0]), y + 0.03 * math.sin(target[0])),
                (x, y),
                arrowprops={'arrowstyle': '->', 'color': palette.GOAL, 'lw': 0.5},
            )
    ax.plot(
        poses[:, 0], poses[:, 1], '.-', color='k', ms=2, lw=0.5, label='pose at each cycle start'
    )
    for k, (px, py) in enumerate(points):
        ax.plot(px, py, 'x', color=palette.GOAL, ms=8, mew=2)
        ax.annotate(str(k + 1), (px, py), textcoords='offset points', xytext=(5, 5), fontsize=8)
    ax.plot(*poses[0, :2], 'o', mfc='none', color=palette.GOAL, ms=8, label='start')
    if zoom:
        xy = np.vstack([poses[:, :2], np.array(points).reshape(-1, 2)])
        low, high = xy.min(axis=0), xy.max(axis=0)
        half = max(float(np.max(high - low)) / 2 + 0.1, 0.15)
        centre = (low + high) / 2
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_aspect('equal')
        ax.set_xlabel('pool x [m]')
        ax.set_ylabel('pool y [m]')
        ax.legend(fontsize=7, loc='best')
        goals = list(dict.fromkeys(d['goal'] for d in run.steering))
        ax.set_title(
            f'steering: {len(decisions)} cycles, goal {"; ".join(goals)}'[:120], fontsize=8
        )


def plot_zoom(ax, run: Run, analysis: Analysis) -> None:
    """The base link at each cycle start, in mm from the first: the net motion that the
    sway of the path hides (the path itself faint behind)."""
    states = run.states
    found = [c for c in analysis.cycles if np.all(np.isfinite(c.start_pose))]
    if not found:
        ax.axis('off')
        return
    usable = [c for c in found if c.usable] or found
    origin = usable[0].start_pose[:2]
    valid = np.flatnonzero(
        states.valid & (states.t >= found[0].start) & (states.t <= found[-1].end)
    )
    valid = valid[:: max(valid.size // MAX_PLOT_POINTS, 1)]
    ax.plot(
        (states.pose[valid, 0] - origin[0]) * 1e3,
        (states.pose[valid, 1] - origin[1]) * 1e3,
        color=palette.OUTLINE,
        lw=0.6,
        alpha=0.6,
        label='base link path',
    )
    at = np.array([c.start_pose[:2] for c in found]) - origin
    ax.plot(at[:, 0] * 1e3, at[:, 1] * 1e3, lw=0.8, **palette.line(palette.MEASURED))
    for wanted, style, label in (
        (True, palette.MEASURED, 'at a usable cycle start'),
        (False, palette.EXCLUDED, 'at an excluded cycle start'),
    ):
        chosen = np.array([c.usable == wanted for c in found])
        if chosen.any():
            ax.plot(
                at[chosen, 0] * 1e3, at[chosen, 1] * 1e3, ms=5, label=label, **palette.points(style)
            )
    shown = (np.array([c.start_pose[:2] for c in usable]) - origin) * 1e3
    margin = np.maximum(0.15 * np.ptp(shown, axis=0), 0.5)
    ax.set_xlim(shown[:, 0].min() - margin[0], shown[:, 0].max() + margin[0])
    ax.set_ylim(shown[:, 1].min() - margin[1], shown[:, 1].max() + margin[1])
    ax.set_xlabel('x from the first usable cycle start [mm]')
    ax.set_ylabel('y from the first usable cycle start [mm]')
    ax.set_title('base link at each cycle start (net motion)', fontsize=10)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
