"""Net motion of many gaits at once: grids of harmonic parameters or lists of gait objects.

All functions broadcast their parameters, evaluate every gait with the spectral engine
(spectral.py) to the stated accuracy `tol` (positions in units of L, rotation in rad) and
return a NetMotion whose arrays have the broadcast shape.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from swimmer_model.gaits.families import (
    Gait,
    GaitError,
    three_link_parameters,
    travelling_wave_parameters,
)
from swimmer_model.physics.geometry import Swimmer
from swimmer_model.physics.spectral import DEFAULT_TOL, NetMotion, Sampler, net_motion_sampled

TWO_PI = 2.0 * math.pi


def harmonic_sampler(amplitudes: np.ndarray, phases: np.ndarray, offsets: np.ndarray) -> Sampler:
    """Sampler of theta_k = offsets_k + amplitudes_k cos(2*pi*s + phases_k), arrays (G, N-1)."""
    amp, ph, off = (np.ascontiguousarray(x.T)[:, :, None] for x in (amplitudes, phases, offsets))

    def sample(s: np.ndarray, which: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        arg = TWO_PI * s + ph[:, which]
        a = amp[:, which]
        return off[:, which] + a * np.cos(arg), -TWO_PI * a * np.sin(arg)

    return sample


def gait_sampler(gaits: Sequence[Gait]) -> Sampler:
    """Sampler of arbitrary periodic gait objects (each over its own period)."""

    def sample(s: np.ndarray, which: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        theta, rate = [], []
        for index in which:
            gait = gaits[index]
            t = s * gait.period
            theta.append(gait.theta(t).T)
            rate.append(gait.period * gait.theta_dot(t).T)
        return np.stack(theta, axis=1), np.stack(rate, axis=1)

    return sample


def _reshape(motion: NetMotion, shape: tuple[int, ...]) -> NetMotion:
    return NetMotion(
        *(np.reshape(x, shape) for x in (motion.X, motion.Y, motion.dbeta)),
        motion.length,
        np.reshape(motion.error, shape),
        np.reshape(motion.samples, shape),
    )


def harmonic_arrays(
    swimmer: Swimmer,
    amplitudes: ArrayLike,
    phases: ArrayLike,
    offsets: ArrayLike | None,
    error: type[ValueError] = GaitError,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Harmonic gait parameters broadcast together to (..., N-1), finite; else error."""
    offsets = 0.0 if offsets is None else offsets
    amp, ph, off = np.broadcast_arrays(
        *(np.asarray(x, dtype=float) for x in (amplitudes, phases, offsets))
    )
    if amp.ndim == 0 or amp.shape[-1] != swimmer.n_joints:
        raise error(
            f'harmonic parameters need a last axis of {swimmer.n_joints} joints, '
            f'got shape {amp.shape}'
        )
    if not (np.all(np.isfinite(amp)) and np.all(np.isfinite(ph)) and np.all(np.isfinite(off))):
        raise error('harmonic parameters must be finite')
    return amp, ph, off


def net_motion_harmonic(
    swimmer: Swimmer,
    amplitudes: ArrayLike,
    phases: ArrayLike,
    offsets: ArrayLike | None = None,
    tol: float = DEFAULT_TOL,
) -> NetMotion:
    """Net motion per period of harmonic gaits; parameters broadcast to (..., N-1) [rad].

    theta_k = offsets_k + amplitudes_k cos(omega*t + phases_k); the result does not depend
    on omega (time invariance), so none is taken. Result arrays have shape (...).
    """
    amp, ph, off = harmonic_arrays(swimmer, amplitudes, phases, offsets)
    lead = amp.shape[:-1]
    flat = [x.reshape(-1, swimmer.n_joints) for x in (amp, ph, off)]
    n_gaits = flat[0].shape[0]
    motion = net_motion_sampled(swimmer, harmonic_sampler(*flat), n_gaits, tol)
    return _reshape(motion, lead)


def net_motion_three_link(
    swimmer: Swimmer,
    eps: ArrayLike,
    phi: ArrayLike,
    gamma: ArrayLike = 0.0,
    tol: float = DEFAULT_TOL,
) -> NetMotion:
    """Net motion of 3-link harmonic gaits (eps, phi, gamma), broadcast together [rad]."""
    if swimmer.n_joints != 2:
        raise GaitError(
            f'the 3-link gait needs a 2-joint swimmer, this one has {swimmer.n_joints} joints'
        )
    return net_motion_harmonic(swimmer, *three_link_parameters(eps, phi, gamma), tol=tol)


def net_motion_wave(
    swimmer: Swimmer, amplitude: ArrayLike, phi: ArrayLike, tol: float = DEFAULT_TOL
) -> NetMotion:
    """Net motion of travelling waves theta_k = A sin(omega*t + k*phi), broadcast (A, phi)."""
    return net_motion_harmonic(
        swimmer, *travelling_wave_parameters(swimmer.n_joints, amplitude, phi), tol=tol
    )


def net_motion_gaits(
    swimmer: Swimmer, gaits: Sequence[Gait], tol: float = DEFAULT_TOL
) -> NetMotion:
    """Net motion per period of a list of periodic gait objects: arrays of shape (len(gaits),)."""
    for gait in gaits:
        if gait.n_joints != swimmer.n_joints:
            raise GaitError(f'gait has {gait.n_joints} joints, swimmer {swimmer.n_joints}')
        if not gait.is_periodic:
            raise GaitError('net motion per period needs a periodic gait (no ramp)')
    return net_motion_sampled(swimmer, gait_sampler(gaits), len(gaits), tol)
