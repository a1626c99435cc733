"""The frames node's core (view.live_frames), without ROS: what goes out for each state and
prediction, in either order, repeated stamps, the paths and the counts."""

import math

import numpy as np
import pytest

from swimmer_bringup.view.live_frames import LiveFrames, MeasuredState, PredictedState
from swimmer_model.physics.geometry import Link, Swimmer

SWIMMER = Swimmer(
    (
        Link(0.15, 0.07, 0.175, 'head'),
        Link(0.15, 0.07, 0.2, 'middle'),
        Link(0.12, 0.05, 0.15, 'tail'),
    ),
    base_link=1,
)
THETA = [0.5, -0.7]


def state(sec: int, valid=True, link_valid=(True, True, True), theta=THETA) -> MeasuredState:
    links = [(1.0 + 0.3 * k, 0.4, 0.1 * k) for k in range(3)]
    return MeasuredState(
        (sec, 0), float(sec), valid, (1.3, 0.4, 0.1), (0.2, 0.0, 0.05), links, link_valid, theta
    )


def prediction(sec: int, x: float = 2.0) -> PredictedState:
    return PredictedState((sec, 0), float(sec), (x, 0.7, -0.3), (x + 0.1, 0.7, -0.3))


def core() -> LiveFrames:
    return LiveFrames(SWIMMER, '/swimmer', path_sample=0.5, path_length=10)


def test_a_state_gives_its_tree_and_its_odometry():
    frames = core()
    (update,) = frames.add_state(state(1))
    assert update.tree == 'measured' and update.stamp == (1, 0)
    assert update.child == 'swimmer/body' and update.pose == (1.3, 0.4, 0.1)
    assert update.twist == (0.2, 0.0, 0.05)
    assert [f.child for f in update.transforms] == [
        'swimmer/body',
        'swimmer/head',
        'swimmer/middle',
        'swimmer/tail',
    ]
    (partial,) = frames.add_state(state(2, link_valid=(True, False, True)))
    assert [f.child for f in partial.transforms] == ['swimmer/body', 'swimmer/head', 'swimmer/tail']
    assert frames.counts['states'] == 2


def test_a_state_that_measured_nothing_gives_nothing_but_still_pairs_its_prediction():
    frames = core()
    assert frames.add_state(state(1, valid=False, link_valid=(False, False, False))) == []
    assert frames.counts['states'] == 0 and not frames.paths['measured'].poses
    (update,) = frames.add_prediction(prediction(1))
    assert update.tree == 'predicted'
    # one invalid but with a tracked link is still drawn
    assert len(frames.add_state(state(2, valid=False, link_valid=(True, False, False)))) == 1


def test_a_prediction_waits_for_its_state_and_is_drawn_at_its_joint_angles():
    frames = core()
    assert frames.add_prediction(prediction(1)) == []  # its state is not here yet
    updates = frames.add_state(state(1))
    assert [u.tree for u in updates] == ['predicted', 'measured']  # the waiting one first
    predicted = updates[0]
    assert predicted.child == 'swimmer/predicted/body' and predicted.pose == (2.0, 0.7, -0.3)
    expected = frames.frames.predicted((2.0, 0.7, -0.3), THETA)
    assert predicted.transforms == expected
    assert predicted.twist == (0.0, 0.0, 0.0)  # the first open-loop pose: no twist yet
    assert [u.tree for u in frames.add_state(state(2))] == ['measured']  # no waiting one
    (second,) = frames.add_prediction(prediction(2, x=2.5))
    assert second.twist == pytest.approx((0.5 * math.cos(0.3), 0.5 * math.sin(0.3), 0.0))
    assert frames.counts['predictions'] == 2


def test_a_prediction_of_a_state_with_the_wrong_joints_is_not_drawn():
    frames = core()
    frames.add_state(state(1, theta=[0.1]))
    assert frames.add_prediction(prediction(1)) == []
    assert frames.counts['predictions'] == 0


def test_a_repeated_stamp_gets_odometry_but_no_transforms_and_is_counted():
    frames = core()
    frames.add_state(state(3))
    (repeat,) = frames.add_state(state(3))
    (older,) = frames.add_state(state(2))
    assert repeat.transforms == [] and older.transforms == []
    assert repeat.pose == (1.3, 0.4, 0.1)
    frames.add_prediction(prediction(3))
    (again,) = frames.add_prediction(prediction(3))
    assert again.transforms == []
    assert frames.counts == {'states': 3, 'predictions': 2, 'repeated stamps': 3}
    assert frames.summary() == '3 states and 2 predictions, 3 with a repeated stamp (no /tf)'


def test_paths_keep_the_measured_body_and_the_open_loop_prediction():
    frames = core()
    for sec in range(1, 4):
        frames.add_state(state(sec))
        frames.add_prediction(prediction(sec))
    assert [p[:2] for p in frames.paths['measured'].poses] == [(float(s), 1.3) for s in (1, 2, 3)]
    np.testing.assert_allclose([p[1] for p in frames.paths['predicted'].poses], [2.1] * 3)


def test_a_state_of_another_robot_is_refused_with_its_reason():
    frames = core()
    assert frames.refusal(3) is None
    assert frames.refusal(5) == 'state with 5 links, the robot has 3: ignored'
