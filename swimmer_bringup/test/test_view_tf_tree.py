"""The viewers' frames core (view.tf_tree), without ROS: frame ids and transforms against
hand-built chains, the twist estimate against a circle, paths, the stamp join."""

import math

import numpy as np
import pytest

from swimmer_bringup.view.tf_tree import (
    PathHistory,
    StampJoin,
    SwimmerFrames,
    TwistEstimator,
    frame_prefix,
    wall_outline,
)
from swimmer_model.physics.geometry import Link, Swimmer

L0, L1, L2 = 0.175, 0.2, 0.15  # [m] joint offsets, all different so a mix-up shows
SWIMMER = Swimmer(
    (Link(0.15, 0.07, L0, 'head'), Link(0.15, 0.07, L1, 'middle'), Link(0.12, 0.05, L2, 'tail')),
    base_link=1,
)


def hand_built_links(theta1: float, theta2: float) -> np.ndarray:
    """Link poses in the middle link's frame, from the chain's geometry directly: joint 1 at
    (-L1, 0), joint 2 at (L1, 0); beta_head = -theta1, beta_tail = theta2."""
    head = (-L1 - L0 * math.cos(-theta1), -L0 * math.sin(-theta1), -theta1)
    tail = (L1 + L2 * math.cos(theta2), L2 * math.sin(theta2), theta2)
    return np.array([head, (0.0, 0.0, 0.0), tail])


def as_array(frames) -> np.ndarray:
    return np.array([(f.x, f.y, f.yaw) for f in frames])


def test_frame_ids_carry_the_robot_namespace():
    frames = SwimmerFrames(SWIMMER, '/lab/swimmer_3link')
    assert frames.body == 'lab/swimmer_3link/body'
    assert frames.links == tuple(f'lab/swimmer_3link/{n}' for n in ('head', 'middle', 'tail'))
    assert frames.predicted_links[2] == 'lab/swimmer_3link/predicted/tail'
    assert (frame_prefix('/'), frame_prefix('/a/')) == ('', 'a/')


def test_measured_frames_put_each_link_in_the_body_frame():
    frames = SwimmerFrames(SWIMMER, '/swimmer')
    body = np.array([1.2, 0.4, 2.9])  # near +pi: the relative yaws must still come out small
    local = hand_built_links(0.5, -0.7)
    c, s = math.cos(body[2]), math.sin(body[2])
    world = np.array(
        [(body[0] + c * x - s * y, body[1] + s * x + c * y, body[2] + yaw) for x, y, yaw in local]
    )
    out = frames.measured(body, world, [True, True, True])
    assert [(f.parent, f.child) for f in out] == [
        ('pool', 'swimmer/body'),
        ('swimmer/body', 'swimmer/head'),
        ('swimmer/body', 'swimmer/middle'),
        ('swimmer/body', 'swimmer/tail'),
    ]
    np.testing.assert_allclose(as_array(out[:1]), [body], atol=1e-12)
    np.testing.assert_allclose(as_array(out[1:]), local, atol=1e-12)
    # An untracked link gets no transform this frame.
    partial = frames.measured(body, world, [True, False, True])
    assert [f.child for f in partial] == ['swimmer/body', 'swimmer/head', 'swimmer/tail']


def test_predicted_frames_are_the_chain_at_the_measured_angles():
    frames = SwimmerFrames(SWIMMER, '/swimmer')
    out = frames.predicted((2.0, 0.7, -0.3), (0.5, -0.7))
    assert out[0].parent == 'pool' and out[0].child == 'swimmer/predicted/body'
    assert [f.parent for f in out[1:]] == ['swimmer/predicted/body'] * 3
    np.testing.assert_allclose(as_array(out[1:]), hand_built_links(0.5, -0.7), atol=1e-12)


def test_rotations_are_unit_quaternions_about_z_and_the_tracker_is_turned_up():
    frames = SwimmerFrames(SWIMMER, '/swimmer')
    for f in frames.predicted((0, 0, 2.5), (0.3, 0.2)):
        qx, qy, qz, qw = f.rotation()
        assert (qx, qy) == (0.0, 0.0)
        assert 2 * math.atan2(qz, qw) == pytest.approx(f.yaw)
    (mocap,) = SwimmerFrames.static('y')
    qx, _, _, qw = mocap.rotation()
    # Motive's +y (up) is the pool's +z: rotate (0, 1, 0) by the quaternion.
    angle = 2 * math.atan2(qx, qw)
    assert (math.cos(angle), math.sin(angle)) == pytest.approx((0.0, 1.0))
    assert SwimmerFrames.static('z')[0].rotation() == (0.0, 0.0, 0.0, 1.0)


def test_twist_estimate_on_a_circle():
    """A body on a circle of radius R at angular rate w, heading along its velocity:
    body-frame twist (R w, 0, w) exactly."""
    radius, rate, dt = 0.8, 0.6, 0.01
    estimator = TwistEstimator()
    assert estimator.update(0.0, (radius, 0.0, math.pi / 2)) == (0.0, 0.0, 0.0)
    for k in range(1, 200):
        t = k * dt
        angle = rate * t
        twist = estimator.update(
            t, (radius * math.cos(angle), radius * math.sin(angle), angle + math.pi / 2)
        )
        # First order: the chord, not the arc, so off by O(w dt) in the lateral part.
        assert twist[0] == pytest.approx(radius * rate, rel=1e-4)
        assert abs(twist[1]) < radius * rate * rate * dt
        assert twist[2] == pytest.approx(rate, rel=1e-9)
    assert estimator.update(1.0, (0, 0, 0)) == (0.0, 0.0, 0.0)  # time went back: no twist


def test_path_keeps_a_pose_per_period_and_the_newest():
    path = PathHistory(period=0.5, length=5)  # binary-exact times: no rounding at the edge
    kept = [path.add(k * 0.125, (k, 0.0, 0.0)) for k in range(50)]
    assert sum(kept) == 13 and kept[0]
    assert [p[1] for p in path.poses] == [32, 36, 40, 44, 48]
    with pytest.raises(ValueError):
        PathHistory(0.0, 5)


def test_stamp_join_pairs_in_either_order_and_forgets_the_oldest():
    join = StampJoin(memory=2)
    assert join.add_state((1, 0), [0.1]) is None
    assert join.add_prediction((1, 0), 'p1') == [0.1]
    assert join.add_prediction((2, 0), 'p2') is None  # waits for its state
    assert join.add_state((2, 0), [0.2]) == 'p2'
    for k in range(3, 6):
        join.add_state((k, 0), [k])
    assert join.add_prediction((1, 0), 'late') is None  # its state is forgotten


def test_wall_outline_is_closed():
    outline = wall_outline(4.01, 1.51)
    assert outline[0] == outline[-1] and (4.01, 1.51) in outline and len(outline) == 5
