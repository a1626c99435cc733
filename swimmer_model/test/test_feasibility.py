"""Feasibility: the ellipse overlap test and the amplitude rule."""

import math

import numpy as np

from swimmer_model.gaits.families import (
    ThreeLinkHarmonic,
    TravellingWave,
    travelling_wave_parameters,
)
from swimmer_model.physics.feasibility import (
    RULE_AMPLITUDE,
    RULE_OVERLAP,
    contact_scale,
    gait_feasible,
    harmonic_feasible,
    rule,
    shapes_feasible,
)
from swimmer_model.physics.geometry import Swimmer
from swimmer_model.physics.kinematics import link_poses

FIVE = Swimmer.paper_five_link()


def _ellipses_overlap(pose_i, pose_j, a_i, b_i, a_j, b_j, points=20000):
    """Brute force: any boundary point of ellipse j strictly inside ellipse i, or vice versa."""
    u = np.linspace(0, 2 * np.pi, points, endpoint=False)

    def inside(pose_a, a_a, b_a, pose_b, a_b, b_b):
        x = pose_b[0] + a_b * np.cos(u) * np.cos(pose_b[2]) - b_b * np.sin(u) * np.sin(pose_b[2])
        y = pose_b[1] + a_b * np.cos(u) * np.sin(pose_b[2]) + b_b * np.sin(u) * np.cos(pose_b[2])
        dx, dy = x - pose_a[0], y - pose_a[1]
        lx = dx * np.cos(pose_a[2]) + dy * np.sin(pose_a[2])
        ly = -dx * np.sin(pose_a[2]) + dy * np.cos(pose_a[2])
        return np.min((lx / a_a) ** 2 + (ly / b_a) ** 2) < 1.0

    return inside(pose_i, a_i, b_i, pose_j, a_j, b_j) or inside(pose_j, a_j, b_j, pose_i, a_i, b_i)


def test_rules_follow_the_geometry():
    assert rule(FIVE) == RULE_OVERLAP
    assert rule(Swimmer.prototype_three_link()) == RULE_OVERLAP
    assert rule(Swimmer.paper_three_link()) == RULE_AMPLITUDE


def test_collinear_links_touch_at_the_gap_ratio():
    """Straight chain: neighbours are 2l apart along their major axes, so they touch when
    scaled by l/a = 1.1; links two apart at 4l/2a = 2.2."""
    scale = contact_scale(FIVE, np.zeros(4))
    np.testing.assert_allclose(scale, [1.1, 2.2, 3.3, 4.4, 1.1, 2.2, 3.3, 1.1, 2.2, 1.1], rtol=1e-8)


def test_circular_links_collide_at_the_analytic_angle():
    """Circles of radius a on joints l from their centres touch at theta = 2 acos(a/l)."""
    swimmer = Swimmer.uniform(3, 1.0, 1.0, 1.25)
    critical = 2 * math.acos(1.0 / 1.25)
    assert shapes_feasible(swimmer, [critical - 1e-6, 0.0])
    assert not shapes_feasible(swimmer, [critical + 1e-6, 0.0])


def test_overlap_matches_brute_force_on_random_shapes():
    rng = np.random.default_rng(11)
    theta = rng.uniform(-2.6, 2.6, size=(60, 4))
    scale = contact_scale(FIVE, theta)
    poses = link_poses(FIVE, theta)
    pairs = [(i, j) for i in range(5) for j in range(i + 1, 5)]
    mismatches = 0
    for s in range(theta.shape[0]):
        for p, (i, j) in enumerate(pairs[:7]):  # neighbours and next neighbours
            if abs(scale[s, p] - 1.0) < 1e-3:
                continue  # too close to tangency for the sampled boundary
            brute = _ellipses_overlap(poses[s, i], poses[s, j], 1.0, 0.5, 1.0, 0.5)
            mismatches += brute != (scale[s, p] < 1.0)
    assert mismatches == 0
    assert np.any(scale < 1) and np.any(scale > 1)


def test_feasible_shapes_agree_with_contact_scale():
    theta = np.random.default_rng(5).uniform(-2.0, 2.0, size=(200, 4))
    np.testing.assert_array_equal(
        shapes_feasible(FIVE, theta), np.all(contact_scale(FIVE, theta) > 1, axis=-1)
    )


def test_amplitude_rule_for_touching_links():
    swimmer = Swimmer.paper_three_link()
    assert harmonic_feasible(swimmer, [3.1, 3.1], [0.0, 1.0])
    assert not harmonic_feasible(swimmer, [3.0, 3.0], [0.0, 1.0], [0.2, 0.2])
    assert gait_feasible(swimmer, ThreeLinkHarmonic(3.0, 1.0))
    assert not gait_feasible(swimmer, ThreeLinkHarmonic(3.3, 1.0))  # checked on samples


def test_wave_feasibility_limited_by_neighbour_collision():
    """In a travelling wave every joint reaches A, so no gait beyond the neighbour collision
    angle of the 5-link case (found by bisection on the contact scale) is feasible."""
    lo, hi = 1.0, 2.0
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if contact_scale(FIVE, [mid, 0, 0, 0])[0] > 1 else (lo, mid)
    amplitudes = np.array([lo - 0.02, lo + 0.02])
    feasible = harmonic_feasible(FIVE, *travelling_wave_parameters(4, amplitudes, 0.8))
    np.testing.assert_array_equal(feasible, [True, False])
    assert gait_feasible(FIVE, TravellingWave(4, 1.2, 0.85))
