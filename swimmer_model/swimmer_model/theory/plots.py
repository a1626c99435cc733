"""Figures of the command line and the reproduction, written with matplotlib's Agg backend."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402 -- the backend must be chosen first
import numpy as np  # noqa: E402
from matplotlib.patches import Ellipse  # noqa: E402

from swimmer_model.physics import se2  # noqa: E402
from swimmer_model.physics.feasibility import RULE_AMPLITUDE, RULE_OVERLAP  # noqa: E402
from swimmer_model.physics.geometry import Swimmer  # noqa: E402
from swimmer_model.physics.kinematics import link_poses  # noqa: E402
from swimmer_model.physics.simulate import Trajectory  # noqa: E402
from swimmer_model.theory.optimize import Optimum  # noqa: E402
from swimmer_model.theory.parameter_sweep import SweepResult  # noqa: E402

OUTLINES = 6
"""Swimmer outlines drawn along a trajectory."""
DPI = 120
INFEASIBLE_LABELS = {RULE_OVERLAP: 'links overlap', RULE_AMPLITUDE: 'a joint angle reaches pi'}


@dataclass(frozen=True)
class Curve:
    """One line of a figure: x, y, legend label and matplotlib style."""

    x: np.ndarray
    y: np.ndarray
    label: str
    style: str = '-'


@dataclass(frozen=True)
class Marker:
    """A marked point of a figure."""

    x: float
    y: float
    label: str
    style: str = 'o'


def _save(fig: plt.Figure, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI, bbox_inches='tight')
    plt.close(fig)
    return path


def plot_trajectory(swimmer: Swimmer, trajectory: Trajectory, path: Path, title: str = '') -> Path:
    """Path of the base link with outlines of the swimmer, and x, y, beta against time."""
    fig, (ax_path, ax_time) = plt.subplots(1, 2, figsize=(12, 4.5))
    length = swimmer.length
    ax_path.plot(
        trajectory.pose[:, 0] / length,
        trajectory.pose[:, 1] / length,
        'k-',
        lw=1,
        label='base link centre',
    )
    picks = np.linspace(0, trajectory.t.size - 1, OUTLINES).astype(int)
    shades = plt.cm.viridis(np.linspace(0.1, 0.9, picks.size))
    for index, colour in zip(picks, shades, strict=True):
        links = se2.compose(trajectory.pose[index], link_poses(swimmer, trajectory.theta[index]))
        for (x, y, angle), a, b in zip(links, swimmer.a, swimmer.b, strict=True):
            ax_path.add_patch(
                Ellipse(
                    (x / length, y / length),
                    2 * a / length,
                    2 * b / length,
                    angle=np.degrees(angle),
                    fill=False,
                    color=colour,
                )
            )
    ax_path.set_aspect('equal')
    ax_path.autoscale_view()
    ax_path.set_xlabel('x / L')
    ax_path.set_ylabel('y / L')
    ax_path.legend(loc='best')
    ax_time.plot(trajectory.t, trajectory.pose[:, 0] / length, label='x / L')
    ax_time.plot(trajectory.t, trajectory.pose[:, 1] / length, label='y / L')
    ax_time.plot(trajectory.t, trajectory.pose[:, 2], label='beta [rad]')
    ax_time.set_xlabel('t [s]')
    ax_time.legend(loc='best')
    ax_time.grid(alpha=0.3)
    fig.suptitle(title)
    return _save(fig, path)


def plot_sweep(
    result: SweepResult, quantity: str, path: Path, optimum: Optimum | None = None, title: str = ''
) -> Path:
    """Filled contours of X/L or d/L over (amplitude, phi), infeasible gaits hatched."""
    values = result.X if quantity == 'X' else result.d
    fig, ax = plt.subplots(figsize=(7, 5.5))
    levels = np.linspace(np.nanmin(values), np.nanmax(values), 31)
    filled = ax.contourf(
        result.amplitude,
        result.phi,
        values.T,
        levels=levels,
        cmap='RdBu_r' if quantity == 'X' else 'viridis',
    )
    fig.colorbar(filled, ax=ax, label=f'{quantity} / L')
    if quantity == 'X' and np.nanmin(values) < 0 < np.nanmax(values):
        ax.contour(
            result.amplitude,
            result.phi,
            values.T,
            levels=[0.0],
            colors='k',
            linewidths=1.0,
            linestyles='--',
        )
    if not np.all(result.feasible):
        ax.contourf(
            result.amplitude,
            result.phi,
            (~result.feasible).T.astype(float),
            levels=[0.5, 1.5],
            colors='none',
            hatches=['//'],
        )
        ax.plot([], [], ' ', label=f'hatched: infeasible ({INFEASIBLE_LABELS[result.rule]})')
    if optimum is not None:
        name = result.amplitude_name
        ax.plot(
            optimum.parameters[name],
            optimum.parameters['phi'],
            'k*',
            ms=14,
            label=f'optimum {quantity}/L = {optimum.value:.4f} at {name} = '
            f'{optimum.parameters[name]:.3f}, phi = {optimum.parameters["phi"]:.3f}',
        )
    ax.set_xlabel(f'{result.amplitude_name} [rad]')
    ax.set_ylabel('phi [rad]')
    ax.set_title(title)
    if ax.get_legend_handles_labels()[1]:
        ax.legend(loc='upper left', fontsize=8, framealpha=0.8)
    return _save(fig, path)


def plot_curves(
    curves: Sequence[Curve],
    markers: Sequence[Marker],
    path: Path,
    xlabel: str,
    ylabel: str,
    title: str = '',
    ylim: tuple[float, float] | None = None,
) -> Path:
    """Line plot of several curves with marked points."""
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for curve in curves:
        ax.plot(curve.x, curve.y, curve.style, label=curve.label)
    for marker in markers:
        ax.plot(marker.x, marker.y, marker.style, ms=8, label=marker.label)
    ax.axhline(0.0, color='grey', lw=0.5)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if ylim is not None:
        ax.set_ylim(*ylim)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc='best', fontsize=8)
    return _save(fig, path)
