"""Steering goals as text: what is accepted becomes the controller's goal; what is not is
refused in one line naming the key, and nothing else changes."""

import math

import pytest

from swimmer_model.config.schema import ConfigError
from swimmer_model.control.goals import parse_goal
from swimmer_model.control.steering_controller import FollowWaypoints, HoldHeading, Pool, ReturnTo

POOL = Pool(4.01, 1.51, 0.10)  # the lab pool less a 10 cm margin from its walls
START = (2.0, 0.755, 0.0)


def test_accepted_goals_become_the_controllers():
    assert parse_goal('{mode: heading, heading: 0.35}', 'goal', POOL).goal() == HoldHeading(0.35)
    waypoints = parse_goal(
        '{"mode": "waypoints", "points": [[2.2, 0.78], [2, 0.83]], "return_to_start": true}',
        'goal',
        POOL,
    )
    assert waypoints.goal(START) == FollowWaypoints(((2.2, 0.78), (2.0, 0.83)), 0.05, START)
    back = parse_goal({'mode': 'return_to_start'}, 'goal', POOL).goal(START)
    assert back == ReturnTo(START, 0.05, math.radians(5.0))
    with pytest.raises(ValueError, match='start pose is not known'):
        waypoints.goal(None)


@pytest.mark.parametrize(
    ('text', 'line'),
    [
        (
            '{mode: waypoints, points: [[3.95, 0.7]]}',
            'goal: points: point 0 (3.95, 0.7) is outside the pool less its 0.1 m margin; '
            'allowed: x in [0.1, 3.91], y in [0.1, 1.41] m',
        ),
        ('{mode: heading}', 'goal: heading: missing for mode heading'),
        ('{mode: heading, heading: .nan}', 'goal: heading: nan is not finite'),
        ('{mode: heading, heading: 1, points: [[1, 1]]}', 'goal: points: is not a key of mode'),
        ('{mode: return, pose: [1, 1]}', 'goal: pose: 2 values; allowed: [x, y, beta]'),
        ('{mode: waypoints, points: []}', 'goal: points: 0 points'),
        ('{mode: waypoints, points: [[1, 1, 1]]}', 'goal: points: point 0 has 3 values'),
        ('{mode: fly}', "goal: mode: 'fly' is not one of the choices"),
        ('[1, 2', 'goal: not YAML or JSON'),
        ('7', 'goal: a goal is a mapping, got int'),
    ],
)
def test_refused_goals_say_why_in_one_line(text, line):
    with pytest.raises(ConfigError) as refused:
        parse_goal(text, 'goal', POOL)
    assert str(refused.value).startswith(line)
    assert '\n' not in str(refused.value)
