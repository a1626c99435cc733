"""Net motion over a grid of (amplitude, phase) of a gait family, optionally on several cores.

Families: "harmonic_3link" (the 3-link gait, amplitude eps, phase phi, fixed offset gamma)
and "travelling_wave" (amplitude A, phase phi). Each grid point also gets its feasibility
(feasibility.py). The grid is cut into chunks evaluated in order by a process pool, and a
callback hears the count of finished gaits, for a progress bar.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from swimmer_model.gaits.families import family_parameters
from swimmer_model.physics.batch import net_motion_harmonic
from swimmer_model.physics.feasibility import harmonic_feasible, rule
from swimmer_model.physics.geometry import Swimmer
from swimmer_model.physics.spectral import DEFAULT_TOL

AMPLITUDE_NAMES = {'harmonic_3link': 'eps', 'travelling_wave': 'A'}
CHUNK_GAITS = 500
"""Gaits per task: big enough to vectorise well, small enough for a smooth progress bar."""


@dataclass(frozen=True)
class SweepResult:
    """Net motion on the grid amplitude (n_a,) x phi (n_p,): arrays (n_a, n_p).

    X, Y, d in units of L; dbeta [rad]; feasible under the swimmer's `rule` (feasibility.py);
    error estimate.
    """

    family: str
    rule: str
    amplitude: np.ndarray
    phi: np.ndarray
    gamma: float
    X: np.ndarray
    Y: np.ndarray
    dbeta: np.ndarray
    feasible: np.ndarray
    error: np.ndarray

    @property
    def amplitude_name(self) -> str:
        return AMPLITUDE_NAMES[self.family]

    @property
    def d(self) -> np.ndarray:
        return np.hypot(self.X, self.Y)

    def write_csv(self, path: str | Path) -> Path:
        """One row per grid point: amplitude, phi [rad], X/L, Y/L, dbeta [rad], d/L,
        feasible (0/1), error estimate."""
        grid_a, grid_p = np.meshgrid(self.amplitude, self.phi, indexing='ij')
        table = np.column_stack(
            [
                x.ravel()
                for x in (
                    grid_a,
                    grid_p,
                    self.X,
                    self.Y,
                    self.dbeta,
                    self.d,
                    self.feasible,
                    self.error,
                )
            ]
        )
        header = f'{self.amplitude_name},phi,X_over_L,Y_over_L,dbeta,d_over_L,feasible,error'
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savetxt(path, table, delimiter=',', header=header, comments='', fmt='%.12g')
        return path


def _chunk(task: tuple) -> np.ndarray:
    """(X/L, Y/L, dbeta, error, feasible) of one chunk of gaits, stacked (5, n)."""
    swimmer, family, amplitude, phi, gamma, tol = task
    params = family_parameters(family, swimmer.n_joints, amplitude, phi, gamma)
    motion = net_motion_harmonic(swimmer, *params, tol=tol)
    return np.stack(
        [
            motion.X_over_L,
            motion.Y_over_L,
            motion.dbeta,
            motion.error,
            harmonic_feasible(swimmer, *params),
        ]
    )


def sweep(
    swimmer: Swimmer,
    family: str,
    amplitude: np.ndarray,
    phi: np.ndarray,
    gamma: float = 0.0,
    workers: int = 1,
    tol: float = DEFAULT_TOL,
    progress: Callable[[int], None] | None = None,
) -> SweepResult:
    """Evaluate the grid amplitude x phi [rad] with `workers` processes (1: in this one)."""
    amplitude, phi = np.asarray(amplitude, dtype=float), np.asarray(phi, dtype=float)
    family_parameters(family, swimmer.n_joints, amplitude[:1], phi[:1], gamma)  # validate
    grid_a, grid_p = np.meshgrid(amplitude, phi, indexing='ij')
    flat_a, flat_p = grid_a.ravel(), grid_p.ravel()
    tasks = [
        (swimmer, family, flat_a[i : i + CHUNK_GAITS], flat_p[i : i + CHUNK_GAITS], gamma, tol)
        for i in range(0, flat_a.size, CHUNK_GAITS)
    ]
    parts = []
    if workers > 1 and len(tasks) > 1:
        with get_context('fork').Pool(min(workers, len(tasks))) as pool:
            for part in pool.imap(_chunk, tasks):
                parts.append(part)
                if progress:
                    progress(part.shape[1])
    else:
        for task in tasks:
            parts.append(_chunk(task))
            if progress:
                progress(parts[-1].shape[1])
    x, y, dbeta, error, feasible = np.concatenate(parts, axis=1).reshape(5, *grid_a.shape)
    return SweepResult(
        family,
        rule(swimmer),
        amplitude,
        phi,
        float(gamma),
        x,
        y,
        dbeta,
        feasible.astype(bool),
        error,
    )
