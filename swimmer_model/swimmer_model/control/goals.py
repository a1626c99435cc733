"""Steering goals as text: one schema for the session file, the node's parameter and the
set_steering_goal service, so a bad goal is refused in the same one-line words everywhere.

    {mode: heading, heading: 0.3}                          # direction of travel [rad]
    {mode: waypoints, points: [[2.2, 0.8], [2.0, 0.85]],   # base-link points [m]
     tolerance: 0.05, return_to_start: true}               # then back to the start pose
    {mode: stay_in_pool}                                   # up and down, off the walls
    {mode: return, pose: [2.0, 0.755, 0.0]}                # to a pose [m, m, rad]
    {mode: return_to_start}                                # to the first steered boundary's pose

Points and poses must lie inside the pool by the wall margin when the pool is known. JSON is
YAML too. Pure.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from typing import Any, Literal

import yaml
from pydantic import ValidationInfo, model_validator

from swimmer_model.config.schema import ConfigError, Problem, Strict, declared, refuse, validate
from swimmer_model.control.steering_controller import (
    FollowWaypoints,
    Goal,
    HoldHeading,
    Pool,
    ReturnTo,
    StayInPool,
)

GOAL_MODES = ('heading', 'waypoints', 'stay_in_pool', 'return', 'return_to_start')
MAX_WAYPOINTS = 100
KEYS_OF = {  # keys each mode takes besides `mode`
    'heading': {'heading'},
    'waypoints': {'points', 'tolerance', 'return_to_start'},
    'stay_in_pool': set(),
    'return': {'pose', 'tolerance', 'heading_tolerance'},
    'return_to_start': {'tolerance', 'heading_tolerance'},
}
REQUIRED_OF = {'heading': {'heading'}, 'waypoints': {'points'}, 'return': {'pose'}}


class GoalConfig(Strict):
    """A steering goal (swimmer_model.control.steering_controller) as text describes it."""

    mode: Literal[GOAL_MODES]
    heading: float = declared(
        0.0, 'rad', 'direction of travel to hold', ge=-2 * math.pi, le=2 * math.pi
    )
    points: list[list[float]] = declared([], 'm', 'waypoints (x, y) of the base link in turn')
    pose: list[float] = declared([], 'm, m, rad', 'pose (x, y, beta) to return to')
    tolerance: float = declared(0.05, 'm', 'distance that counts as reached', ge=0.01, le=1.0)
    heading_tolerance: float = declared(
        math.radians(5.0), 'rad', 'heading error that counts as arrived', ge=0.01, le=math.pi
    )
    return_to_start: bool = declared(False, '', 'after the waypoints, back to the start pose')

    @model_validator(mode='after')
    def _rules(self, info: ValidationInfo) -> GoalConfig:
        given = self.model_fields_set - {'mode'}
        stray = sorted(given - KEYS_OF[self.mode])
        if stray:
            raise refuse(
                stray[0], f'is not a key of mode {self.mode}', str(sorted(KEYS_OF[self.mode]))
            )
        missing = sorted(REQUIRED_OF.get(self.mode, set()) - given)
        if missing:
            raise refuse(missing[0], f'missing for mode {self.mode}', 'see the goal examples')
        pool: Pool | None = (info.context or {}).get('pool')
        if self.mode == 'waypoints':
            if not 1 <= len(self.points) <= MAX_WAYPOINTS:
                raise refuse(
                    'points', f'{len(self.points)} points', f'1 to {MAX_WAYPOINTS} points [x, y]'
                )
            for k, point in enumerate(self.points):
                if len(point) != 2:
                    raise refuse('points', f'point {k} has {len(point)} values', '[x, y] [m]')
                _inside(pool, point, f'point {k}', 'points')
        if self.mode == 'return':
            if len(self.pose) != 3:
                raise refuse('pose', f'{len(self.pose)} values', '[x, y, beta] [m, m, rad]')
            _inside(pool, self.pose[:2], 'the pose', 'pose')
        return self

    def goal(self, start: Sequence[float] | None = None) -> Goal:
        """The controller's goal; `start` is the pose (x, y, beta) the gait started at (for
        return_to_start; ValueError without it)."""
        if self.mode in ('return_to_start',) or (self.mode == 'waypoints' and self.return_to_start):
            if start is None:
                raise ValueError(f'mode {self.mode}: the start pose is not known yet')
            start = tuple(float(v) for v in start)
        if self.mode == 'heading':
            return HoldHeading(self.heading)
        if self.mode == 'stay_in_pool':
            return StayInPool()
        if self.mode == 'waypoints':
            points = tuple((float(x), float(y)) for x, y in self.points)
            return FollowWaypoints(points, self.tolerance, start if self.return_to_start else None)
        pose = tuple(self.pose) if self.mode == 'return' else start
        return ReturnTo(pose, self.tolerance, self.heading_tolerance)

    @property
    def needs_start(self) -> bool:
        return self.mode == 'return_to_start' or (self.mode == 'waypoints' and self.return_to_start)

    def text(self) -> str:
        """The goal as one line of JSON (valid YAML), only the keys that were given."""
        return json.dumps(self.model_dump(include={'mode'} | self.model_fields_set))


def _inside(pool: Pool | None, point: Sequence[float], what: str, key: str) -> None:
    if pool is None:
        return
    x, y = point
    m = pool.margin
    if not (m <= x <= pool.length - m and m <= y <= pool.width - m):
        raise refuse(
            key,
            f'{what} ({x:g}, {y:g}) is outside the pool less its {m:g} m margin',
            f'x in [{m:g}, {pool.length - m:g}], y in [{m:g}, {pool.width - m:g}] m',
        )


def parse_goal(
    goal: str | Mapping[str, Any],
    source: str,
    pool: Pool | None = None,
    prefix: tuple = (),
) -> GoalConfig:
    """A goal from YAML/JSON text or a mapping, checked (inside `pool` if given); ConfigError
    with one line per problem (the source and the key path under `prefix`)."""
    if isinstance(goal, str):
        try:
            goal = yaml.safe_load(goal)
        except yaml.YAMLError as error:
            mark = getattr(error, 'problem_mark', None)
            where = f' at column {mark.column + 1}' if mark is not None else ''
            problem = f'not YAML or JSON{where}: {getattr(error, "problem", error)}'
            raise ConfigError([Problem(source, None, '.'.join(prefix), problem)]) from None
    if not isinstance(goal, Mapping):
        raise ConfigError(
            [
                Problem(
                    source,
                    None,
                    '.'.join(prefix),
                    f'a goal is a mapping, got {type(goal).__name__}',
                    '{mode: heading|waypoints|stay_in_pool|return|return_to_start, ...}',
                )
            ]
        )
    goal = {
        k: _floats(v) if k in ('points', 'pose', 'heading', 'tolerance') else v
        for k, v in goal.items()
    }
    return validate(GoalConfig, goal, source, context={'pool': pool}, prefix=prefix)


def _floats(value: Any) -> Any:
    """Integers where metres or radians are meant (YAML's `2` for 2.0) as floats."""
    if isinstance(value, bool):
        return value
    if isinstance(value, int):
        return float(value)
    if isinstance(value, list):
        return [_floats(v) for v in value]
    return value
