"""The local connection against an independent brute-force construction of the dynamics."""

import numpy as np
import pytest

from swimmer_model.physics.connection import body_velocity, connection
from swimmer_model.physics.geometry import GeometryError, Link, Swimmer

STEP = 1e-20  # complex-step size: derivatives exact to rounding


def _world_link_poses(swimmer: Swimmer, q: np.ndarray) -> list[np.ndarray]:
    """Link poses in the world for q = (x, y, beta, theta...), walking the chain outward
    from the base link with explicit trigonometry (no code shared with the library)."""
    x, y, beta, theta = q[0], q[1], q[2], q[3:]
    n, base, l_ = swimmer.n_links, swimmer.base_link, swimmer.l
    angle = [None] * n
    centre = [None] * n
    angle[base], centre[base] = beta, np.array([x, y])
    for k in range(base + 1, n):
        angle[k] = angle[k - 1] + theta[k - 1]
        joint = centre[k - 1] + l_[k - 1] * np.array([np.cos(angle[k - 1]), np.sin(angle[k - 1])])
        centre[k] = joint + l_[k] * np.array([np.cos(angle[k]), np.sin(angle[k])])
    for k in range(base - 1, -1, -1):
        angle[k] = angle[k + 1] - theta[k]
        joint = centre[k + 1] - l_[k + 1] * np.array([np.cos(angle[k + 1]), np.sin(angle[k + 1])])
        centre[k] = joint - l_[k] * np.array([np.cos(angle[k]), np.sin(angle[k])])
    return [np.array([centre[k][0], centre[k][1], angle[k]]) for k in range(n)]


def _link_jacobians(swimmer: Swimmer, theta: np.ndarray) -> list[np.ndarray]:
    """Per link, d(link velocity in its own frame)/d(x_dot, y_dot, beta_dot, theta_dot),
    (3, 3 + N-1), by complex step at the identity pose (where world and body velocities
    coincide)."""
    dof = 3 + swimmer.n_joints
    q0 = np.concatenate([np.zeros(3), theta]).astype(complex)
    jacobians = [np.zeros((3, dof)) for _ in range(swimmer.n_links)]
    for i in range(dof):
        q = q0.copy()
        q[i] += 1j * STEP
        for k, pose in enumerate(_world_link_poses(swimmer, q)):
            jacobians[k][:, i] = pose.imag / STEP
    poses = _world_link_poses(swimmer, q0.real)
    result = []
    for k in range(swimmer.n_links):
        c, s = np.cos(poses[k][2]), np.sin(poses[k][2])
        result.append(np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]]) @ jacobians[k])
    return result


def _brute_force_connection(swimmer: Swimmer, theta: np.ndarray) -> np.ndarray:
    """A = -H_bb^-1 H_bs with H = sum J_k^T (M_k + delta M'_k) J_k, the inertia written out
    here and the Jacobians by complex step."""
    dof = 3 + swimmer.n_joints
    rho, delta = swimmer.density, swimmer.delta
    h = np.zeros((dof, dof))
    for link, j in zip(swimmer.links, _link_jacobians(swimmer, theta), strict=True):
        mass = rho * np.pi * link.a * link.b
        inertia = np.diag([mass, mass, mass * (link.a**2 + link.b**2) / 4])
        added = (
            delta * rho * np.pi * np.diag([link.b**2, link.a**2, (link.a**2 - link.b**2) ** 2 / 8])
        )
        h += j.T @ (inertia + added) @ j
    return -np.linalg.solve(h[:3, :3], h[:3, 3:])


SWIMMERS = [
    Swimmer.paper_three_link(),
    Swimmer.paper_five_link(delta=0.3),
    Swimmer(
        (Link(0.1, 0.04, 0.12), Link(0.2, 0.05, 0.2), Link(0.15, 0.1, 0.18), Link(0.1, 0.09, 0.1)),
        base_link=2,
        delta=0.7,
    ),
    Swimmer.prototype_three_link().with_base_link(0),
]


@pytest.mark.parametrize('swimmer', SWIMMERS, ids=lambda s: s.name or 'irregular')
def test_connection_matches_brute_force(swimmer):
    rng = np.random.default_rng(7)
    for _ in range(4):
        theta = rng.uniform(-2.5, 2.5, swimmer.n_joints)
        expected = _brute_force_connection(swimmer, theta)
        np.testing.assert_allclose(
            connection(swimmer, theta), expected, rtol=1e-10, atol=1e-12 * np.abs(expected).max()
        )


def test_batch_matches_single_and_velocity():
    swimmer = SWIMMERS[2]
    rng = np.random.default_rng(3)
    theta = rng.normal(size=(4, 5, 3))
    rate = rng.normal(size=(4, 5, 3))
    batch = connection(swimmer, theta)
    velocity = body_velocity(swimmer, theta, rate)
    assert batch.shape == (4, 5, 3, 3) and velocity.shape == (4, 5, 3)
    for index in np.ndindex(4, 5):
        single = connection(swimmer, theta[index])
        np.testing.assert_allclose(batch[index], single, rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(velocity[index], single @ rate[index], rtol=1e-12, atol=1e-14)


def test_density_cancels():
    theta = np.array([0.4, -1.2, 0.8, 0.1])
    light = Swimmer.paper_five_link().with_density(1.0)
    heavy = light.with_density(1000.0)
    np.testing.assert_allclose(connection(light, theta), connection(heavy, theta), rtol=1e-12)


def test_complex_angles_give_exact_derivatives():
    """The connection is analytic: the complex step equals a central difference."""
    swimmer = Swimmer.paper_three_link()
    theta, direction, h = np.array([0.7, -0.3]), np.array([1.0, 0.5]), 1e-5
    complex_step = connection(swimmer, theta + 1e-30j * direction).imag / 1e-30
    central = (
        connection(swimmer, theta + h * direction) - connection(swimmer, theta - h * direction)
    ) / (2 * h)
    np.testing.assert_allclose(complex_step, central, rtol=1e-7, atol=1e-10)


def test_straight_symmetric_swimmer_does_not_turn_or_surge():
    """By front-back and left-right symmetry of a straight symmetric 3-link chain, bending
    both joints equally (a C) gives no rotation, and opposite bends give no sideways motion."""
    swimmer = Swimmer.paper_three_link()
    a = connection(swimmer, np.zeros(2))
    assert a[2] @ [1.0, 1.0] == pytest.approx(0.0, abs=1e-15)
    assert a[1] @ [1.0, -1.0] == pytest.approx(0.0, abs=1e-15)
    assert abs(a[0]).max() < 1e-15  # surge is second order in the shape change


def test_shape_errors():
    swimmer = Swimmer.paper_three_link()
    with pytest.raises(GeometryError):
        connection(swimmer, np.zeros(3))
    with pytest.raises(GeometryError):
        body_velocity(swimmer, np.zeros(2), np.zeros((2, 2)))
