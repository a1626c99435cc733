"""Dynamics with external forces: the perfect fluid without them, an independent brute-force
integration with them, and a drag that only ever takes energy out."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from test_connection import _link_jacobians

from swimmer_model.gaits.families import ThreeLinkHarmonic, TravellingWave, three_link_parameters
from swimmer_model.physics import se2
from swimmer_model.physics.connection import connection
from swimmer_model.physics.drag import DragCoefficients, LinkResistance, drag_power
from swimmer_model.physics.dynamics import (
    forced_history,
    harmonic_motion,
    kinetic_energy,
    link_velocities,
    shape_terms,
)
from swimmer_model.physics.geometry import GeometryError, Swimmer
from swimmer_model.physics.simulate import net_motion, predict_history

OMEGA = 2.0 * math.pi * 0.25
THREE = Swimmer.prototype_three_link(delta=0.05)
FIVE = Swimmer.prototype_five_link(delta=0.05)
FLOATING_THREE = THREE.immersed((0.0021, 0.0045, 0.0021), (0.7, 1.6, 0.7))
CASES = [
    (THREE, ThreeLinkHarmonic(0.78, 0.25, omega=OMEGA)),
    (THREE, ThreeLinkHarmonic(0.7, 1.0, gamma=0.3, omega=OMEGA)),
    (FIVE, TravellingWave(4, 0.48, -math.pi / 4, omega=OMEGA)),
]
IDS = ['3link', '3link-turning', '5link']


def samples(gait, t_end, rate=200.0):
    t = np.arange(round(t_end * rate) + 1) / rate
    return t, gait.theta(t), gait.theta_dot(t)


@pytest.mark.parametrize('swimmer, gait', CASES, ids=IDS)
def test_without_forces_the_motion_is_the_perfect_fluids(swimmer, gait):
    t, theta, rate = samples(gait, 8.0)
    for rates in (None, rate):  # finite-difference rates and given rates
        model = predict_history(swimmer, t, theta, rates, pose0=(1.0, 0.5, 0.3)).pose
        forced = forced_history(swimmer, None, t, theta, (1.0, 0.5, 0.3), theta_dot=rates)
        np.testing.assert_allclose(forced.pose, model, rtol=0, atol=1e-10)
        assert np.all(forced.momentum == 0.0)
        zero = forced_history(
            swimmer, LinkResistance.none(swimmer.n_links), t, theta, (1, 0.5, 0.3)
        )
        np.testing.assert_allclose(
            zero.pose, predict_history(swimmer, t, theta, pose0=(1, 0.5, 0.3)).pose, atol=1e-10
        )


def test_without_forces_the_twist_is_the_connection_times_the_shape_rate():
    rng = np.random.default_rng(3)
    theta, rate = rng.normal(0, 0.8, (50, 4)), rng.normal(0, 2.0, (50, 4))
    terms = shape_terms(FIVE, theta, rate)
    expected = np.einsum('bij,bj->bi', connection(FIVE, theta), rate)
    np.testing.assert_allclose(terms.twist.T, expected, atol=1e-12)


def _base_link_drag_history(swimmer, t, theta, c):
    """The old pool's drag, -c M_bb v_b on the base link alone (explicit Euler): a force
    that acts on the shape's own motion and so propels."""
    rates = np.gradient(theta, t, axis=0, edge_order=2)
    pose, momentum = np.zeros(3), np.zeros(3)
    for k in range(t.size - 1):
        h = t[k + 1] - t[k]
        terms = shape_terms(swimmer, theta[k], rates[k])
        i11, i12, i13, i22, i23, i33 = terms.inverse
        inverse = np.array([[i11, i12, i13], [i12, i22, i23], [i13, i23, i33]])
        twist = terms.twist + inverse @ momentum
        pose = se2.compose(pose, se2.exp(h * twist))
        u, w, omega = twist
        px, py, _ = momentum
        momentum = momentum + h * (
            np.array([omega * py, -omega * px, w * px - u * py])
            - c * np.linalg.solve(inverse, twist)
        )
    return pose


def test_a_drag_on_every_links_own_momentum_leaves_the_motion_unchanged():
    """-c times each link's momentum sums to -c P, and P stays zero from rest: the perfect
    fluid's motion exactly. The old base-link drag -c M_bb v_b fails this check badly."""
    swimmer, gait = CASES[0]
    t, theta, _ = samples(gait, 8.0)
    model = predict_history(swimmer, t, theta).pose
    uniform = forced_history(swimmer, LinkResistance.proportional(swimmer, 0.5), t, theta)
    np.testing.assert_allclose(uniform.pose, model, atol=1e-10)
    assert np.abs(uniform.momentum).max() < 1e-12
    old = _base_link_drag_history(swimmer, t, theta, 0.5)
    assert abs(old[0] - model[-1, 0]) > 2.0 * abs(model[-1, 0])  # it propels


def _independent_rhs(swimmer, resistance, gait):
    """q = (x, y, beta, P): H(theta) and the link Jacobians by complex step, link velocities,
    forces and wrench written out here (test_connection's brute-force chain)."""
    dof = 3 + swimmer.n_joints
    diag = swimmer.link_inertia()

    def rhs(time, state):
        theta, rate = gait.theta(time), gait.theta_dot(time)
        link_jac = _link_jacobians(swimmer, theta)
        h = np.zeros((dof, dof))
        for k, j in enumerate(link_jac):
            h += j.T @ np.diag(diag[k]) @ j
        momentum = state[3:]
        v_b = np.linalg.solve(h[:3, :3], momentum - h[:3, 3:] @ rate)
        wrench = np.zeros(3)
        for k, j in enumerate(link_jac):
            v = j @ np.concatenate([v_b, rate])
            f = -(resistance.linear[k] + resistance.quadratic[k] * np.abs(v)) * v
            wrench += j[:, :3].T @ f
        u, w, omega = v_b
        px, py, _ = momentum
        p_dot = np.array([omega * py, -omega * px, w * px - u * py]) + wrench
        x_dot, y_dot = se2.rotate(state[2], u, w)
        return np.concatenate([[x_dot, y_dot, omega], p_dot])

    return rhs


@pytest.mark.parametrize(
    'swimmer, gait',
    [
        (FLOATING_THREE, ThreeLinkHarmonic(0.78, 1.0, gamma=0.2, omega=OMEGA)),
        (
            FIVE.immersed((0.003, 0.003, 0.007, 0.003, 0.003)),
            TravellingWave(4, 0.48, -math.pi / 4, omega=OMEGA),
        ),
    ],
    ids=['3link-floating-turning', '5link'],
)
def test_with_drag_the_motion_is_an_independent_integrations(swimmer, gait):
    resistance = LinkResistance.from_geometry(swimmer)
    t, theta, rate = samples(gait, 4.0, rate=500.0)
    ours = forced_history(swimmer, resistance, t, theta, theta_dot=rate)
    reference = solve_ivp(
        _independent_rhs(swimmer, resistance, gait),
        (0.0, t[-1]),
        np.zeros(6),
        method='DOP853',
        rtol=1e-10,
        atol=1e-13,
        t_eval=t[::250],
    )
    np.testing.assert_allclose(ours.pose[::250], reference.y[:3].T, rtol=0, atol=1e-7)
    np.testing.assert_allclose(ours.momentum[::250], reference.y[3:].T, rtol=0, atol=1e-8)
    assert np.abs(ours.pose[-1, :2]).max() > 0.01  # it moved: the check has something to see


@pytest.mark.parametrize('part', ['linear', 'quadratic', 'both'])
def test_a_swimmer_that_stops_shaping_coasts_to_rest_and_never_speeds_up(part):
    swimmer = FLOATING_THREE
    full = LinkResistance.from_geometry(swimmer)
    resistance = full.scaled(part != 'quadratic', part != 'linear')
    gait = ThreeLinkHarmonic(0.78, 1.0, omega=OMEGA)
    stop = 5.0  # mid-stroke, bent and moving
    t = np.arange(0.0, 40.0, 0.005)
    theta = gait.theta(np.minimum(t, stop))
    rates = np.where((t <= stop)[:, None], gait.theta_dot(t), 0.0)
    history = forced_history(swimmer, resistance, t, theta, theta_dot=rates)
    after = t >= stop
    terms = shape_terms(swimmer, theta[after], np.zeros_like(theta[after]))
    energy = kinetic_energy(terms, history.momentum[after].T)
    assert energy[0] > 0.0
    assert np.all(np.diff(energy) <= 1e-15 * energy[0])  # never speeds up
    # linear drag: exponential decay; quadratic drag alone: v ~ 1/t, slow at these speeds
    assert energy[-1] < (1e-6 if part != 'quadratic' else 0.5) * energy[0]
    speed = np.linalg.norm(np.diff(history.pose[after, :2], axis=0), axis=1)
    assert speed[-1] < speed[0]


def test_the_drag_power_on_the_links_is_never_positive():
    swimmer = FLOATING_THREE
    resistance = LinkResistance.from_geometry(swimmer)
    rng = np.random.default_rng(5)
    theta, rate = rng.normal(0, 0.8, (200, 2)), rng.normal(0, 3.0, (200, 2))
    terms = shape_terms(swimmer, theta, rate)
    velocity = link_velocities(terms, rng.normal(0, 0.3, (3, 200)))
    power = drag_power(resistance, velocity)
    assert power.shape == (200,) and np.all(power <= 0.0) and power.min() < -1e-4


def test_a_propelling_resistance_is_refused():
    with pytest.raises(GeometryError, match='never propels'):
        LinkResistance(-np.ones((3, 3)), np.zeros((3, 3)))
    with pytest.raises(GeometryError, match='immersed depths'):
        LinkResistance.from_geometry(THREE)


def test_the_rotational_drag_is_the_normal_drag_summed_along_the_link():
    swimmer = FLOATING_THREE
    coefficients = DragCoefficients(normal=1.6, tangential=0.6, viscosity=0.0)
    resistance = LinkResistance.from_geometry(swimmer, coefficients)
    a, depth, omega = swimmer.a[1], swimmer.depths[1], 1.3
    s = np.linspace(-a, a, 200001)
    per_length = 0.5 * 1000.0 * 1.6 * depth * np.abs(omega * s) * omega * s  # [N/m]
    torque = np.trapezoid(per_length * s, s)
    assert resistance.quadratic[1, 2] * omega * omega == pytest.approx(torque, rel=1e-6)
    assert resistance.quadratic[1, 1] == pytest.approx(0.5 * 1000.0 * 1.6 * 2 * a * depth)


def test_periodic_motion_is_frequency_independent_only_without_drag():
    eps, phi = np.array([0.78, 0.78, 0.5]), np.array([0.25, 1.5, 1.0])
    gait = three_link_parameters(eps, phi)
    swimmer = FLOATING_THREE
    for frequency in (0.25, 1.0):
        nets = harmonic_motion(swimmer, None, *gait, frequency, cycles=2, steps_per_cycle=200)
        for k in range(3):
            expected = net_motion(swimmer, ThreeLinkHarmonic(eps[k], phi[k]))
            np.testing.assert_allclose(
                nets[k, 1], [expected.X, expected.Y, expected.dbeta], atol=1e-9
            )
    drag = LinkResistance.from_geometry(swimmer)
    slow = harmonic_motion(swimmer, drag, *gait, 0.25)[:, -1, 0]
    fast = harmonic_motion(swimmer, drag, *gait, 1.0)[:, -1, 0]
    assert np.all(np.abs(fast - slow) > 0.02 * np.abs(slow))
