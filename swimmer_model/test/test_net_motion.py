"""Net motion per period and trajectories: spectral engine against references and symmetries."""

import math

import numpy as np
import pytest

from swimmer_model.gaits.families import (
    AmplitudeRamp,
    Gait,
    HarmonicGait,
    ThreeLinkHarmonic,
    TravellingWave,
)
from swimmer_model.physics import se2
from swimmer_model.physics.batch import (
    gait_sampler,
    net_motion_gaits,
    net_motion_harmonic,
    net_motion_three_link,
    net_motion_wave,
)
from swimmer_model.physics.geometry import Link, Swimmer
from swimmer_model.physics.kinematics import link_poses
from swimmer_model.physics.simulate import net_motion, ode_net_motion, trajectory
from swimmer_model.physics.spectral import ConvergenceWarning, net_motion_sampled

PAPER3 = Swimmer.paper_three_link()
PAPER5 = Swimmer.paper_five_link()
IRREGULAR = Swimmer(
    (Link(0.1, 0.04, 0.12), Link(0.2, 0.05, 0.2), Link(0.15, 0.1, 0.18), Link(0.1, 0.09, 0.1)),
    base_link=2,
    delta=0.7,
)


class TwoHarmonicGait(Gait):
    """A user gait that is not a single harmonic: theta = c1 cos(t + p) + c2 cos(2t)."""

    def __init__(self, c1, c2, p):
        self.c1, self.c2, self.p = np.array(c1), np.array(c2), np.array(p)
        self.n_joints, self.period = self.c1.size, 2 * math.pi

    def theta(self, t):
        t = np.asarray(t, dtype=float)[..., None]
        return self.c1 * np.cos(t + self.p) + self.c2 * np.cos(2 * t)

    def theta_dot(self, t):
        t = np.asarray(t, dtype=float)[..., None]
        return -self.c1 * np.sin(t + self.p) - 2 * self.c2 * np.sin(2 * t)


CASES = [
    (PAPER3, ThreeLinkHarmonic(1.2, 1.0, 0.3)),
    (PAPER3, ThreeLinkHarmonic(3.1, 2.0)),
    (PAPER5, TravellingWave(4, 1.2, 0.85)),
    (Swimmer.prototype_three_link(), HarmonicGait([0.7, 0.5], [0.0, 1.9], [0.1, -0.2], 3.0)),
    (IRREGULAR, HarmonicGait([0.6, 0.9, 0.4], [0.3, -1.0, 2.0], [0.2, 0.0, -0.4], 0.5)),
    (IRREGULAR, TwoHarmonicGait([0.5, 0.8, 0.3], [0.2, -0.3, 0.4], [0.0, 1.0, 2.0])),
]


def _as_array(motion):
    return np.array([motion.X, motion.Y, motion.dbeta])


@pytest.mark.parametrize('swimmer, gait', CASES)
def test_matches_tight_ode_reference(swimmer, gait):
    spectral = net_motion(swimmer, gait)
    reference = ode_net_motion(swimmer, gait)  # DOP853, rtol 1e-12
    scale = np.array([swimmer.length, swimmer.length, 1.0])
    np.testing.assert_allclose(
        _as_array(spectral) / scale, _as_array(reference) / scale, rtol=0, atol=1e-10
    )
    assert spectral.error < 1e-10


@pytest.mark.parametrize('tol', [1e-5, 1e-8])
def test_accuracy_contract(tol):
    """Reported error estimates below tol, and actual errors below tol, at loose tolerances."""
    gaits = [ThreeLinkHarmonic(e, p) for e, p in [(3.1, 1.3), (2.5, 2.9), (0.4, 0.2)]]
    motion = net_motion_gaits(PAPER3, gaits, tol=tol)
    for index, gait in enumerate(gaits):
        reference = ode_net_motion(PAPER3, gait)
        assert abs(motion.X[index] - reference.X) / PAPER3.length < tol
        assert abs(motion.dbeta[index] - reference.dbeta) < tol
    assert np.all(motion.error < tol)


def test_sanity_figure_of_model_md():
    """eta = 1/3, alpha = 0.5, phi = pi/2: X peaks near eps = 1.65 rad at about 0.079 L."""
    eps = np.linspace(1.0, 2.3, 131)
    x = net_motion_three_link(PAPER3, eps, math.pi / 2).X_over_L
    assert eps[np.argmax(x)] == pytest.approx(1.65, abs=0.02)
    assert x.max() == pytest.approx(0.079, abs=0.001)


def test_reciprocal_gaits_do_not_move():
    eps = np.linspace(0.1, 3.0, 7)
    for phi in (0.0, math.pi):
        motion = net_motion_three_link(PAPER3, eps, phi, gamma=0.2)
        assert np.abs(_as_array(motion)).max() < 1e-13
        wave = net_motion_wave(PAPER5, eps / 2, phi)
        assert np.abs(_as_array(wave)).max() < 1e-12


def test_symmetric_three_link_gait_goes_straight():
    eps, phi = np.meshgrid(np.linspace(0.2, 3.0, 8), np.linspace(0.1, 3.0, 8))
    motion = net_motion_three_link(PAPER3, eps, phi)
    assert np.abs(motion.Y).max() < 1e-14 and np.abs(motion.dbeta).max() < 1e-14
    assert np.all(motion.X[eps < 1.0] > 0)  # forward for phi in (0, pi) at small amplitude


def test_time_reversal_reverses_motion():
    """phi -> -phi is the same shape path run backwards: the inverse displacement."""
    forward = net_motion_three_link(PAPER3, 1.4, 0.9, 0.25)
    backward = net_motion_three_link(PAPER3, 1.4, -0.9, 0.25)
    inverse = se2.inverse(_as_array(forward))
    np.testing.assert_allclose(_as_array(backward), inverse, atol=1e-13)


@pytest.mark.parametrize('swimmer, gait', [CASES[0], CASES[4]])
def test_base_link_choice_changes_only_the_reference_frame(swimmer, gait):
    """The frame of link b' is the frame of link b composed with the shape's relative pose h,
    at every time; per period the net motion is conjugated, h0^-1 g h0: Delta_beta is the same
    for every base (and d too when Delta_beta = 0)."""
    reference = trajectory(swimmer, gait, periods=2, samples_per_period=40)
    net = _as_array(net_motion(swimmer, gait))
    for base in range(swimmer.n_links):
        other = swimmer.with_base_link(base)
        relative = link_poses(swimmer, reference.theta)[:, base]
        moved = trajectory(other, gait, periods=2, samples_per_period=40, pose0=relative[0])
        np.testing.assert_allclose(
            moved.pose, se2.compose(reference.pose, relative), atol=1e-10 * swimmer.length
        )
        conjugated = se2.compose(se2.inverse(relative[0]), se2.compose(net, relative[0]))
        np.testing.assert_allclose(
            _as_array(net_motion(other, gait)), conjugated, atol=1e-12 * swimmer.length
        )


def test_distance_does_not_depend_on_base_link_for_straight_swimming():
    gait = TravellingWave(4, 1.0, 0.8)
    distances = [net_motion(PAPER5.with_base_link(b), gait).d for b in range(5)]
    assert net_motion(PAPER5, gait).dbeta == pytest.approx(0.0, abs=1e-13)
    np.testing.assert_allclose(distances, distances[2], rtol=1e-11)


def test_density_cancels():
    gait = TravellingWave(4, 0.9, 0.7)
    light = net_motion(PAPER5.with_density(1.0), gait)
    heavy = net_motion(PAPER5.with_density(1000.0), gait)
    np.testing.assert_allclose(_as_array(light), _as_array(heavy), rtol=1e-12, atol=1e-15)


def test_time_scaling_does_not_change_the_path():
    slow, fast = ThreeLinkHarmonic(1.1, 1.2, 0.2), ThreeLinkHarmonic(1.1, 1.2, 0.2, omega=3.7)
    np.testing.assert_allclose(
        _as_array(net_motion(PAPER3, slow)), _as_array(net_motion(PAPER3, fast)), atol=1e-14
    )
    a = trajectory(PAPER3, slow, periods=2, samples_per_period=30)
    b = trajectory(PAPER3, fast, periods=2, samples_per_period=30)
    np.testing.assert_allclose(b.t * 3.7, a.t)
    np.testing.assert_allclose(a.pose, b.pose, atol=1e-13)


def test_motion_vanishes_linearly_with_added_mass():
    """Without fluid (delta -> 0) momentum conservation pins the centre of mass, so the
    straight symmetric gait does not move: X is O(delta), X(2 delta)/X(delta) -> 2."""
    gait = ThreeLinkHarmonic(1.0, math.pi / 2)
    small = [net_motion(PAPER3.with_delta(d), gait).X for d in (1e-4, 2e-4)]
    assert small[1] / small[0] == pytest.approx(2.0, rel=1e-3)
    assert abs(small[0]) < 1e-3 * abs(net_motion(PAPER3, gait).X)


def test_batch_agrees_with_single_gaits():
    eps, phi = np.meshgrid([0.5, 1.5, 2.9], [0.3, 1.6])
    grid = net_motion_three_link(PAPER3, eps, phi, 0.1)
    assert grid.X.shape == (2, 3)
    for index in np.ndindex(2, 3):
        single = net_motion(PAPER3, ThreeLinkHarmonic(eps[index], phi[index], 0.1))
        assert abs(single.X - grid.X[index]) < 1e-13
        assert abs(single.dbeta - grid.dbeta[index]) < 1e-13
    gaits = [HarmonicGait([0.6, 0.9, 0.4], [0.3, p, 2.0]) for p in (-1.0, 0.5)]
    listed = net_motion_gaits(IRREGULAR, gaits)
    harmonic = net_motion_harmonic(
        IRREGULAR, [[0.6, 0.9, 0.4]] * 2, [[0.3, -1.0, 2.0], [0.3, 0.5, 2.0]]
    )
    np.testing.assert_allclose(_as_array(listed), _as_array(harmonic), atol=1e-13)


def test_convergence_warning_when_samples_run_out():
    sampler = gait_sampler([ThreeLinkHarmonic(3.1, 2.0)])
    with pytest.warns(ConvergenceWarning):
        motion = net_motion_sampled(PAPER3, sampler, 1, tol=1e-12, max_samples=16)
    assert motion.error[0] > 1e-12


def test_periodic_trajectory_matches_ode_inside_the_period():
    swimmer, gait = CASES[0]
    dense = trajectory(swimmer, gait, periods=3, samples_per_period=25)
    ramped = trajectory(swimmer, AmplitudeRamp(gait, 0, 3), samples_per_period=25)  # ODE path
    np.testing.assert_allclose(dense.t, ramped.t, atol=1e-12)
    np.testing.assert_allclose(dense.pose, ramped.pose, atol=1e-9)
    step = _as_array(net_motion(swimmer, gait))
    np.testing.assert_allclose(
        dense.pose[-1], se2.compose(se2.compose(step, step), step), atol=1e-12
    )


def test_ramped_trajectory_starts_and_ends_straight():
    gait = AmplitudeRamp(ThreeLinkHarmonic(1.2, 1.0), 1, 2)
    path = trajectory(PAPER3, gait, samples_per_period=30)
    assert path.t[-1] == pytest.approx(4 * gait.period)
    np.testing.assert_allclose(path.theta[[0, -1]], 0.0, atol=1e-12)
    steady = net_motion(PAPER3, gait.gait).X
    assert 2 * steady < path.net()[0] < 4 * steady  # two full cycles plus partial ramps


def test_open_ended_ramp_runs_for_the_requested_periods():
    """After one cycle of ramp in the gait holds: the second period moves by one step."""
    gait = ThreeLinkHarmonic(1.2, 1.0, 0.2)
    path = trajectory(PAPER3, AmplitudeRamp(gait, 1), periods=2, samples_per_period=20)
    assert path.t[-1] == pytest.approx(2 * gait.period)
    np.testing.assert_allclose(path.theta[0], 0.0, atol=1e-12)
    second = se2.compose(se2.inverse(path.pose[20]), path.pose[-1])
    np.testing.assert_allclose(second, _as_array(net_motion(PAPER3, gait)), atol=1e-9)
