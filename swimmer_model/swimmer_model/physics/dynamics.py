"""Swimmer-plus-fluid dynamics with external forces: the momentum the perfect fluid keeps at zero.

The body-frame momentum of bodies plus fluid, P = M_bb v_b + M_bs theta_dot (3,), evolves
under the external wrench W the perfect fluid lacks (SE(2) Euler-Poincare with forcing):
    dP/dt = ad*_{v_b} P + W,   ad*_v P = (Omega P_y, -Omega P_x, w P_x - u P_y),
and the body moves with v_b = A(theta) theta_dot + M_bb^-1 P, q_b_dot = R(beta) v_b. The
shape is prescribed (servos). The wrench is the sum over links of the resistive forces of
drag.py on each link's velocity through the water, W = sum_k J_k^T f_k. With no force and
P(0) = 0, P stays exactly zero and this is the perfect-fluid connection (connection.py).

Each step integrates P by the two-stage Gauss-Legendre collocation at the same Gauss points
where the pose takes its 4th-order Magnus step (simulate.py), so with zero force the poses
are the library's `predict_history` to rounding. Frozen shape: the kinetic energy
1/2 P . M_bb^-1 P can only decrease (its rate is v_b . W <= 0).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from swimmer_model.physics import se2
from swimmer_model.physics.batch import harmonic_arrays, harmonic_sampler
from swimmer_model.physics.connection import locked_inertia, velocity_from_inertia
from swimmer_model.physics.drag import LinkResistance
from swimmer_model.physics.geometry import GeometryError, Swimmer
from swimmer_model.physics.kinematics import chain_matrices
from swimmer_model.physics.simulate import (
    GAUSS_NODES,
    accumulate,
    gauss_shapes,
    history_rates,
    magnus_increments,
)

SQRT3_6 = math.sqrt(3.0) / 6.0
GAUSS_MATRIX = np.array([[0.25, 0.25 - SQRT3_6], [0.25 + SQRT3_6, 0.25]])
"""Butcher matrix of the two-stage Gauss-Legendre method (nodes GAUSS_NODES)."""
MAX_ITERATIONS = 8
ITERATION_TOL = 1e-8
"""The collocation's fixed-point iteration stops at this relative change of the stages."""


@dataclass(frozen=True)
class ShapeTerms:
    """What the dynamics needs at a batch of shapes and rates (batch shape S), components
    first so that every operation is elementwise over the batch.

    twist: v_b of zero momentum, A theta_dot (3, *S); inverse: entries 11, 12, 13, 22, 23, 33
    of M_bb^-1 (6, *S); cos, sin: link angles in the base frame (N, *S); lever_t, lever_n:
    the tangential and normal link velocities per unit base rotation rate (N, *S);
    link_shape: link velocities (tangential, normal, rotational) from the shape rate alone
    (3, N, *S).
    """

    twist: np.ndarray
    inverse: np.ndarray
    cos: np.ndarray
    sin: np.ndarray
    lever_t: np.ndarray
    lever_n: np.ndarray
    link_shape: np.ndarray

    def __getitem__(self, index) -> ShapeTerms:
        """The terms of part of the batch (an index into S)."""
        index = index if isinstance(index, tuple) else (index,)
        return ShapeTerms(
            self.twist[(slice(None), *index)],
            self.inverse[(slice(None), *index)],
            self.cos[(slice(None), *index)],
            self.sin[(slice(None), *index)],
            self.lever_t[(slice(None), *index)],
            self.lever_n[(slice(None), *index)],
            self.link_shape[(slice(None), slice(None), *index)],
        )


def shape_terms(swimmer: Swimmer, theta: ArrayLike, rate: ArrayLike) -> ShapeTerms:
    """ShapeTerms for shapes theta and rates (*S, N-1) [rad, rad/s]."""
    theta, rate = np.asarray(theta, dtype=float), np.asarray(rate, dtype=float)
    if theta.shape != rate.shape or theta.shape[-1:] != (swimmer.n_joints,):
        raise GeometryError(f'need shapes and rates (..., {swimmer.n_joints}), got {theta.shape}')
    lead = theta.shape[:-1]
    theta_jm = theta.reshape(-1, swimmer.n_joints).T
    rate_jm = rate.reshape(-1, swimmer.n_joints).T
    locked = locked_inertia(swimmer, theta_jm)
    twist = velocity_from_inertia(swimmer, locked, rate_jm)  # (3, B)
    frames = locked.frames
    sign = chain_matrices(swimmer).rotation_sign
    link_rate = sign @ rate_jm
    qx = sign @ (rate_jm * frames.joint_x)
    qy = sign @ (rate_jm * frames.joint_y)
    vx = qy - link_rate * frames.centre_y  # link centre velocity from the shape, base frame
    vy = link_rate * frames.centre_x - qx
    c, s, rx, ry = frames.cos, frames.sin, frames.centre_x, frames.centre_y
    n = swimmer.n_links
    return ShapeTerms(
        twist.reshape(3, *lead),
        np.stack(locked.inverse).reshape(6, *lead),
        c.reshape(n, *lead),
        s.reshape(n, *lead),
        (s * rx - c * ry).reshape(n, *lead),
        (c * rx + s * ry).reshape(n, *lead),
        np.stack([c * vx + s * vy, -s * vx + c * vy, link_rate]).reshape(3, n, *lead),
    )


def coadjoint(twist: np.ndarray, momentum: np.ndarray) -> np.ndarray:
    """ad*_v P for twists and momenta (3, ...): the momentum's rate without forces."""
    u, w, omega = twist
    px, py = momentum[0], momentum[1]
    return np.array([omega * py, -omega * px, w * px - u * py])


def body_twist(terms: ShapeTerms, momentum: np.ndarray) -> np.ndarray:
    """v_b = A theta_dot + M_bb^-1 P (3, ...)."""
    i11, i12, i13, i22, i23, i33 = terms.inverse
    px, py, pw = momentum
    return terms.twist + np.array(
        [
            i11 * px + i12 * py + i13 * pw,
            i12 * px + i22 * py + i23 * pw,
            i13 * px + i23 * py + i33 * pw,
        ]
    )


def link_velocities(terms: ShapeTerms, twist: np.ndarray) -> np.ndarray:
    """Each link's velocity through the water in its own frame (3, N, ...)."""
    u, w, omega = twist[0][None], twist[1][None], twist[2][None]
    c, s = terms.cos, terms.sin
    shape_u, shape_w, shape_omega = terms.link_shape
    return np.array(
        [
            shape_u + c * u + s * w + terms.lever_t * omega,
            shape_w - s * u + c * w + terms.lever_n * omega,
            shape_omega + omega,
        ]
    )


def wrench(terms: ShapeTerms, forces: np.ndarray) -> np.ndarray:
    """Body-frame wrench (3, ...) of link-frame forces (3, N, ...): sum_k J_k^T f_k."""
    f_t, f_n, torque = forces
    c, s = terms.cos, terms.sin
    return np.array(
        [
            (c * f_t - s * f_n).sum(axis=0),
            (s * f_t + c * f_n).sum(axis=0),
            (terms.lever_t * f_t + terms.lever_n * f_n + torque).sum(axis=0),
        ]
    )


def momentum_rate(
    terms: ShapeTerms, resistance: LinkResistance | None, momentum: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(dP/dt, v_b) at the shapes of `terms` with momentum P (3, ...)."""
    twist = body_twist(terms, momentum)
    rate = coadjoint(twist, momentum)
    if resistance is not None and resistance.nonzero:
        rate = rate + wrench(terms, resistance.forces(link_velocities(terms, twist)))
    return rate, twist


def gauss_step(
    first: ShapeTerms,
    second: ShapeTerms,
    resistance: LinkResistance | None,
    h: ArrayLike,
    momentum: np.ndarray,
    guess: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """One step of length h (...) [s] from momentum (3, ...), shapes at the Gauss points:
    returns the body-frame displacement (3, ...), the momentum at the step's end and the
    two stages (momentum rates), a good guess for the next step's."""
    h = np.asarray(h, dtype=float)
    a = GAUSS_MATRIX * h[..., None, None] if h.ndim else GAUSS_MATRIX * float(h)
    if guess is None:
        k0 = momentum_rate(first, resistance, momentum)[0]
        guess = (k0, k0)
    stage = list(guess)
    forced = resistance is not None and resistance.nonzero
    last = None
    for _ in range(MAX_ITERATIONS if forced or np.any(momentum) else 1):
        p1 = momentum + a[..., 0, 0] * stage[0] + a[..., 0, 1] * stage[1]
        p2 = momentum + a[..., 1, 0] * stage[0] + a[..., 1, 1] * stage[1]
        k1 = momentum_rate(first, resistance, p1)[0]
        k2 = momentum_rate(second, resistance, p2)[0]
        change = np.abs(k1 - stage[0]).max() + np.abs(k2 - stage[1]).max()
        scale = np.abs(k1).max() + np.abs(k2).max()
        stage = [k1, k2]
        # the error left is about the change times the contraction seen (change / last)
        left = change if last is None or last == 0.0 else change * min(1.0, change / last)
        if left <= ITERATION_TOL * scale or scale == 0.0:
            break
        last = change
    p1 = momentum + a[..., 0, 0] * stage[0] + a[..., 0, 1] * stage[1]
    p2 = momentum + a[..., 1, 0] * stage[0] + a[..., 1, 1] * stage[1]
    v1, v2 = body_twist(first, p1), body_twist(second, p2)
    # the Magnus step over both Gauss points, one interval per member of the batch
    twists = np.stack([v1.reshape(3, -1), v2.reshape(3, -1)], axis=-1).reshape(3, -1)
    dt = np.broadcast_to(h, v1.shape[1:]).reshape(-1)
    step = magnus_increments(twists, dt).T.reshape(v1.shape)
    return step, momentum + 0.5 * h * (stage[0] + stage[1]), (stage[0], stage[1])


@dataclass(frozen=True)
class ForcedHistory:
    """Poses (K, 3) and momenta (K, 3) at sample times t (K,) [s]."""

    t: np.ndarray
    pose: np.ndarray
    momentum: np.ndarray


def forced_history(
    swimmer: Swimmer,
    resistance: LinkResistance | None,
    t: ArrayLike,
    theta: ArrayLike,
    pose0: ArrayLike = (0.0, 0.0, 0.0),
    momentum0: ArrayLike = (0.0, 0.0, 0.0),
    theta_dot: ArrayLike | None = None,
) -> ForcedHistory:
    """Poses from joint-angle samples theta (K, N-1) at times t (K,), as predict_history does
    (Hermite path, rates by finite differences unless given), under the resistance."""
    t, theta = np.asarray(t, dtype=float), np.asarray(theta, dtype=float)
    if t.ndim != 1 or t.size < 2 or theta.shape != (t.size, swimmer.n_joints):
        raise GeometryError(f'need t (K >= 2,) and theta (K, {swimmer.n_joints})')
    rates = history_rates(t, theta) if theta_dot is None else np.asarray(theta_dot, float)
    dt = np.diff(t)
    shape, shape_rate = gauss_shapes(
        dt,
        theta[:-1],
        theta[1:],
        None if rates is None else rates[:-1],
        None if rates is None else rates[1:],
    )  # joint-major (N-1, 2K)
    n = swimmer.n_joints
    terms = shape_terms(swimmer, shape.T.reshape(-1, 2, n), shape_rate.T.reshape(-1, 2, n))
    momentum = np.array(momentum0, dtype=float)
    momenta, steps, guess, previous = [momentum], [], None, None
    for k, h in enumerate(dt):
        step, momentum, stages = gauss_step(
            terms[k, 0], terms[k, 1], resistance, h, momentum, guess
        )
        # the next step's stages, extrapolated from the last two steps'
        guess = (
            stages
            if previous is None
            else (2 * stages[0] - previous[0], 2 * stages[1] - previous[1])
        )
        previous = stages
        steps.append(step)
        momenta.append(momentum)
    pose = accumulate(np.asarray(pose0, dtype=float), np.array(steps))
    return ForcedHistory(t, pose, np.array(momenta))


def periodic_motion(
    swimmer: Swimmer,
    resistance: LinkResistance | None,
    theta: Callable[[float], tuple[np.ndarray, np.ndarray]],
    period: ArrayLike,
    cycles: int = 3,
    steps_per_cycle: int = 200,
) -> np.ndarray:
    """Net displacement of each cycle of B gaits started from rest: (B, cycles, 3), each in
    the frame of its cycle's start [m, m, rad].

    theta(s) -> (shapes, d shapes / ds) of shape (B, N-1) at the cycle fraction s (a float);
    period (B,) [s]: with drag the motion depends on it, without it does not.
    """
    period = np.atleast_1d(np.asarray(period, dtype=float))
    h = period / steps_per_cycle
    shape0, _ = theta(0.0)
    batch = np.asarray(shape0).shape[0]
    momentum = np.zeros((3, batch))
    pose = np.zeros((batch, 3))
    starts, nets, guess = pose.copy(), [], None
    for step in range(cycles * steps_per_cycle):
        nodes = []
        for node in GAUSS_NODES:
            shape, ds = theta((step + node) / steps_per_cycle % 1.0)
            nodes.append(shape_terms(swimmer, shape, np.asarray(ds) / period[:, None]))
        increment, momentum, guess = gauss_step(nodes[0], nodes[1], resistance, h, momentum, guess)
        pose = se2.compose(pose, increment.T)
        if (step + 1) % steps_per_cycle == 0:
            nets.append(se2.compose(se2.inverse(starts), pose))
            starts = pose.copy()
    return np.stack(nets, axis=1)


def harmonic_motion(
    swimmer: Swimmer,
    resistance: LinkResistance | None,
    amplitudes: ArrayLike,
    phases: ArrayLike,
    offsets: ArrayLike | None,
    frequency: ArrayLike,
    cycles: int = 3,
    steps_per_cycle: int = 100,
) -> np.ndarray:
    """Net displacement per cycle (..., cycles, 3) of harmonic gaits started from rest,
    theta_k = offsets_k + amplitudes_k cos(2 pi f t + phases_k), parameters broadcast to
    (..., N-1) [rad] with the frequency f (...) [Hz]; the last cycle is the steady one."""
    amp, ph, off = harmonic_arrays(swimmer, amplitudes, phases, offsets, GeometryError)
    frequency = np.asarray(frequency, dtype=float)
    lead = np.broadcast_shapes(amp.shape[:-1], frequency.shape)
    flat = [
        np.broadcast_to(x, (*lead, swimmer.n_joints)).reshape(-1, swimmer.n_joints)
        for x in (amp, ph, off)
    ]
    period = 1.0 / np.broadcast_to(frequency, lead).reshape(-1)
    if not np.all(np.isfinite(period) & (period > 0)):
        raise GeometryError('gait frequencies must be positive and finite')
    sample = harmonic_sampler(*flat)
    which = np.arange(period.size)

    def theta(s: float) -> tuple[np.ndarray, np.ndarray]:
        shape, rate = sample(np.array([s]), which)
        return shape[:, :, 0].T, rate[:, :, 0].T

    nets = periodic_motion(swimmer, resistance, theta, period, cycles, steps_per_cycle)
    return nets.reshape(*lead, cycles, 3)


def kinetic_energy(terms: ShapeTerms, momentum: np.ndarray) -> np.ndarray:
    """1/2 P . M_bb^-1 P (...) [J] for momenta (3, ...): the energy of the locked body's
    motion relative to the shape's (all of it once the shape stops)."""
    return 0.5 * (momentum * (body_twist(terms, momentum) - terms.twist)).sum(axis=0)
