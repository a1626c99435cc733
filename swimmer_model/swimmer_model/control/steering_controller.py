"""Steering by gait modulation: hold a heading, follow waypoints, patrol, return; off the walls.

Once per cycle, at the cycle boundary, the controller reads the measured base-link pose
(x, y, beta) in the pool frame and chooses the gait of the cycle after the next one (the
next one is already on its way to the servos): the offset for the turn, the phase's sign
for the direction of travel. Its feedforward is the model's motion per cycle for the robot's
geometry (CycleMap); its feedback is the measured motion per cycle. What the model gets
wrong (a servo's calibration offset turns the swimmer, drag shortens the stride, a wall)
is learned online as a turn bias [rad/cycle] and a stride scale, each an exponential average
of the measured residual.

Amplitude for speed: where the stride really swum (the measured/model ratio, not capped as the
prediction's scale is) would step over a target's arrival circle, the last APPROACH_STRIDES
strides to a waypoint or a return pose run the same gait at a smaller amplitude
(`approach_map`), so the swimmer lands within the tolerance instead of shuttling past it. In
the lab water the stride falls steeply with the amplitude (eps 0.78 -> 0.4 at phi pi/2:
6.2 -> 1.0 cm per cycle at 0.5 Hz); in the perfect fluid it is small enough already.

Headings are directions of travel: the base link's yaw plus the direction of the net
displacement in the body frame (CycleMap.travel_angle), so swimming backwards (phase
reversed) travels at beta + pi, roughly. Lengths in metres, angles in radians.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from swimmer_model.control.cycle_map import CycleMap, SteeringCommand
from swimmer_model.physics import se2
from swimmer_model.physics.kinematics import link_poses

TURN_GAIN = 0.35  # fraction of the heading error corrected per cycle
LEARNING_RATE = 0.25  # weight of the latest cycle in the learned bias and scale
LOOKAHEAD_CYCLES = 20  # cycles each candidate arc is rolled out
CANDIDATE_OFFSETS = 9  # held offsets tried per direction
GUARD_FACTOR = 1.2  # rollouts must keep this many margins from the walls
LANE_ANGLE = math.radians(12.0)  # steepest tilt of the body across the long axis
LANE_LENGTH = 0.3  # [m] distance over which a cross-track error is steered out
LANE_RUN = 0.3  # [m] past the point before the lane approach reverses
ARRIVAL_FACTOR = 0.6  # a point counts as reached within this fraction of its tolerance
FINAL_APPROACH = 0.10  # [m] from a return's target, steer to its heading
APPROACH_STRIDES = 3.0  # within this many measured strides of a target, the approach gait
OUTLINE_POINTS = 12  # points per link ellipse in the footprint
FOOTPRINT_PHASES = 16  # shapes per cycle in the footprint


@dataclass(frozen=True)
class Pool:
    """The pool's inner rectangle [0, length] x [0, width] [m] and the wall margin [m]."""

    length: float
    width: float
    margin: float = 0.10


@dataclass(frozen=True)
class HoldHeading:
    heading: float  # direction of travel [rad]


@dataclass(frozen=True)
class StayInPool:
    """Swim up and down the pool's long axis, reversing before a wall."""


@dataclass(frozen=True)
class FollowWaypoints:
    """Reach each point (x, y) [m] of the base link in turn, within tolerance [m]; then, with
    `then_return`, return to that pose (x, y, beta) within the same tolerance."""

    points: tuple[tuple[float, float], ...]
    tolerance: float = 0.05
    then_return: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class ReturnTo:
    """Bring the base link back to a pose (x, y, beta) [m, m, rad]."""

    pose: tuple[float, float, float]
    tolerance: float = 0.05  # [m]
    heading_tolerance: float = math.radians(5.0)


Goal = HoldHeading | StayInPool | FollowWaypoints | ReturnTo


@dataclass(frozen=True)
class Decision:
    """What the controller chose at a cycle boundary: the next cycle's command (None: stop),
    why, and where it aims (the target point or heading, for the record)."""

    gait: SteeringCommand | None
    mode: str
    target: tuple[float, ...]
    heading_error: float  # [rad]
    bias: float  # learned turn bias [rad/cycle]
    stride_scale: float  # learned measured/model stride ratio
    clearance: float  # predicted wall clearance of the footprint [m]; inf without a pool


@dataclass
class SteeringController:
    """Per-cycle steering of one gait (family, amplitude, phase) by its offset and direction.

    Call `decide(pose)` at every cycle boundary with the measured base-link pose; the
    returned gait is for the cycle after the one that is starting now.
    """

    cycle_map: CycleMap
    goal: Goal
    pool: Pool | None = None
    approach_map: CycleMap | None = None  # the gait at a smaller amplitude, near targets
    bias: float = 0.0
    stride_scale: float = 1.0
    stride_ratio: float = 1.0  # measured/model stride, not capped: the stride really swum
    _commands: list[SteeringCommand] = field(default_factory=list)  # cycles k-1 and k
    _ended: tuple[SteeringCommand, SteeringCommand] | None = None  # cycles k-2 and k-1
    _last_pose: np.ndarray | None = None
    _waypoint: int = 0
    _lane_direction: int = 0  # travel direction of the lane approach, 0 not yet chosen

    def __post_init__(self) -> None:
        base = replace(self.cycle_map.gait, offset=0.0, direction=1)
        self._commands = [base, base]
        self._ended = (base, base)
        self._footprint = self._footprint_points()

    def set_goal(self, goal: Goal) -> None:
        """A new goal from the next decision on (waypoints from the first)."""
        self.goal, self._waypoint, self._lane_direction = goal, 0, 0

    def hold(self) -> None:
        """No measured pose at this boundary: the cycle after it keeps the current gait (the
        gait generator holds the last one set), and nothing is learned across the gap."""
        previous, current = self._commands
        self._ended = (previous, current)
        self._commands = [current, current]
        self._last_pose = None

    # -- prediction -------------------------------------------------------------------------
    def _map(self, gait: SteeringCommand) -> CycleMap:
        """The table of this gait's amplitude."""
        approach = self.approach_map
        if approach is not None and gait.amplitude == approach.gait.amplitude:
            return approach
        return self.cycle_map

    def _cycle_motion(self, old: SteeringCommand, new: SteeringCommand) -> np.ndarray:
        """Motion of a cycle that blends from old to new, corrected by what was learned."""
        motion = 0.5 * (
            self._map(old).motion(old.offset, old.direction)
            + self._map(new).motion(new.offset, new.direction)
        )
        return np.array(
            [motion[0] * self.stride_scale, motion[1] * self.stride_scale, motion[2] + self.bias]
        )

    def _learn(self, pose: np.ndarray) -> None:
        if self._last_pose is None:
            return
        measured = se2.compose(se2.inverse(self._last_pose), pose)
        measured[2] = se2.wrap(pose[2] - self._last_pose[2])
        model = self._cycle_motion(*self._ended)
        model_turn = model[2] - self.bias
        self.bias += LEARNING_RATE * (measured[2] - model_turn - self.bias)
        stride = math.hypot(*(model[:2] / self.stride_scale))
        if stride > 1e-6:
            ratio = math.hypot(*measured[:2]) / stride
            self.stride_ratio += LEARNING_RATE * (ratio - self.stride_ratio)
            self.stride_scale += LEARNING_RATE * (min(max(ratio, 0.2), 5.0) - self.stride_scale)

    # -- geometry ---------------------------------------------------------------------------
    def _footprint_points(self) -> np.ndarray:
        """Outline points (M, 2) of every link over a cycle, in the body frame at its start."""
        swimmer = self.cycle_map.swimmer
        amps, phases, offsets = self.cycle_map.gait.params().arrays()
        s = np.linspace(0.0, 2.0 * math.pi, FOOTPRINT_PHASES, endpoint=False)
        poses = link_poses(swimmer, offsets + amps * np.cos(s[:, None] + phases))  # (S, N, 3)
        u = np.linspace(0.0, 2.0 * math.pi, OUTLINE_POINTS, endpoint=False)
        ex = np.asarray(swimmer.a)[:, None] * np.cos(u)  # (N, U), along each link
        ey = np.asarray(swimmer.b)[:, None] * np.sin(u)
        c, s_ = np.cos(poses[..., 2:3]), np.sin(poses[..., 2:3])  # (S, N, 1)
        x = poses[..., 0:1] + c * ex - s_ * ey
        y = poses[..., 1:2] + s_ * ex + c * ey
        return np.stack([x.ravel(), y.ravel()], axis=-1)

    def clearance(self, pose: np.ndarray) -> float:
        """Smallest distance [m] from the footprint at a base pose to a wall (negative: through)."""
        if self.pool is None:
            return math.inf
        c, s = math.cos(pose[2]), math.sin(pose[2])
        x = pose[0] + c * self._footprint[:, 0] - s * self._footprint[:, 1]
        y = pose[1] + s * self._footprint[:, 0] + c * self._footprint[:, 1]
        return float(min(x.min(), self.pool.length - x.max(), y.min(), self.pool.width - y.max()))

    # -- decisions --------------------------------------------------------------------------
    def _travel(self, beta: float, direction: int) -> float:
        return beta + self.cycle_map.travel_angle(0.0, direction)

    def _turn_gait(
        self, predicted: np.ndarray, heading: float, direction: int, gain: float = TURN_GAIN
    ) -> tuple[SteeringCommand, float]:
        error = se2.wrap(heading - self._travel(predicted[2], direction))
        want = gain * error - self.bias
        offset = self.cycle_map.offset_for_turn(want, direction)
        return replace(self.cycle_map.gait, offset=offset, direction=direction), error

    def decide(self, pose: Sequence[float]) -> Decision:
        """At the boundary starting cycle k, from the measured pose there, choose cycle k+1.

        Cycle k (decided one boundary ago) blends from cycle k-1's gait to its own; the
        pose at its end is predicted from the model and what was learned, and cycle k+1's
        gait is chosen from that prediction.
        """
        pose = np.asarray(pose, dtype=float)
        self._learn(pose)
        previous, current = self._commands
        predicted = se2.compose(pose, self._cycle_motion(previous, current))
        gait, mode, target, error = self._choose(predicted)
        clearance = self.clearance(predicted)
        if gait is not None and self.pool is not None:
            gait, mode = self._guard(predicted, gait, mode)
        self._ended = (previous, current)
        self._commands = [current, gait if gait is not None else current]
        self._last_pose = pose
        return Decision(gait, mode, target, error, self.bias, self.stride_scale, clearance)

    def _choose(
        self, predicted: np.ndarray
    ) -> tuple[SteeringCommand | None, str, tuple[float, ...], float]:
        goal = self.goal
        if isinstance(goal, HoldHeading):
            direction = self._commands[-1].direction
            gait, error = self._turn_gait(predicted, goal.heading, direction)
            return gait, 'heading', (goal.heading,), error
        if isinstance(goal, StayInPool):
            return self._patrol(predicted)
        if isinstance(goal, FollowWaypoints):
            points = goal.points
            while self._waypoint < len(points) and (
                math.dist(predicted[:2], points[self._waypoint]) < goal.tolerance * ARRIVAL_FACTOR
            ):
                self._waypoint += 1
            if self._waypoint == len(points):
                if goal.then_return is not None:  # on to the return, from this cycle
                    self.set_goal(ReturnTo(tuple(goal.then_return), goal.tolerance))
                    return self._choose(predicted)
                return None, 'waypoints: done', (), 0.0
            gait, error = self._lane(predicted, points[self._waypoint], None, goal.tolerance)
            return gait, f'waypoint {self._waypoint}', tuple(points[self._waypoint]), error
        distance = math.dist(predicted[:2], goal.pose[:2])
        heading_error = se2.wrap(goal.pose[2] - predicted[2])
        if distance < goal.tolerance * ARRIVAL_FACTOR and abs(heading_error) < (
            goal.heading_tolerance * ARRIVAL_FACTOR
        ):
            return None, 'return: done', tuple(goal.pose), heading_error
        final = goal.pose[2] if distance < FINAL_APPROACH else None
        gait, error = self._lane(predicted, goal.pose[:2], final, goal.tolerance)
        return gait, 'return', tuple(goal.pose), error

    def _lane_map(
        self, predicted: np.ndarray, point: Sequence[float], tolerance: float
    ) -> CycleMap:
        """The approach gait where the full gait's measured stride would step over the
        arrival circle, within APPROACH_STRIDES of those strides of the point; else the full
        gait."""
        stride = self.stride_ratio * math.hypot(*self.cycle_map.motion(0.0)[:2])
        if (
            self.approach_map is not None
            and stride > tolerance * ARRIVAL_FACTOR
            and math.dist(predicted[:2], point) < APPROACH_STRIDES * stride
        ):
            return self.approach_map
        return self.cycle_map

    def _lane(
        self,
        predicted: np.ndarray,
        point: Sequence[float],
        final_yaw: float | None,
        tolerance: float,
    ) -> tuple[SteeringCommand, float]:
        """Reach a point along a lane: the line through it parallel to the pool's long axis.

        In a pool barely wider than the swimmer is long it cannot turn across the pool near
        the side walls, but it swims forward and back equally well. So the body stays along
        the long axis (0 or pi), the travel direction (the phase's sign) carries it toward
        the point's x, and the body tilts toward the lane by atan(cross-track / LANE_LENGTH),
        at most LANE_ANGLE (a Stanley-type law: the cross-track error decays along the way).
        It runs on past the point by LANE_RUN, then comes back: shuttling along the lane
        until it passes within the tolerance. final_yaw, when given,
        replaces the tilt (the last centimetres of a return, to arrive at a heading).
        """
        axis = 0.0 if math.cos(predicted[2]) >= 0.0 else math.pi
        along = (point[0] - predicted[0]) * math.cos(axis)  # ahead (+) or behind (-)
        cross = (predicted[1] - point[1]) * math.cos(axis)  # left of the lane (+)
        if self._lane_direction == 0 or self._lane_direction * along < -LANE_RUN:
            self._lane_direction = 1 if along >= 0.0 else -1  # shuttle back past the point
        direction = self._lane_direction
        tilt = max(-LANE_ANGLE, min(LANE_ANGLE, math.atan(cross / LANE_LENGTH)))
        yaw = axis - direction * tilt if final_yaw is None else final_yaw
        error = se2.wrap(yaw - predicted[2])
        want = TURN_GAIN * error - self.bias
        cycle_map = self._lane_map(predicted, point, tolerance)
        offset = cycle_map.offset_for_turn(want, direction)
        return replace(cycle_map.gait, offset=offset, direction=direction), error

    def _candidates(self, allow_reverse: bool) -> list[SteeringCommand]:
        directions = (1, -1) if allow_reverse else (self._commands[-1].direction,)
        return [
            replace(self.cycle_map.gait, offset=float(g), direction=d)
            for d in directions
            for g in np.linspace(
                -self.cycle_map.max_offset, self.cycle_map.max_offset, CANDIDATE_OFFSETS
            )
        ]

    def _search(self, predicted: np.ndarray, cost, allow_reverse: bool) -> SteeringCommand:
        """The lowest-cost candidate whose rollout stays clear of the walls (else the one
        that stays clearest)."""
        best, best_cost, safest, safest_clearance = None, math.inf, None, -math.inf
        for gait in self._candidates(allow_reverse):
            poses = self._rollout(predicted, gait, LOOKAHEAD_CYCLES)
            clear = min(self.clearance(pose) for pose in poses)
            if clear > safest_clearance:
                safest, safest_clearance = gait, clear
            if self.pool is not None and clear < self.pool.margin * GUARD_FACTOR:
                continue
            value = cost(gait, poses)
            if value < best_cost:
                best, best_cost = gait, value
        return best if best is not None else safest

    def _rollout(self, pose: np.ndarray, gait: SteeringCommand, cycles: int) -> np.ndarray:
        """Poses (cycles, 3) after each of `cycles` cycles: one blending into gait, then
        straight on in its direction (the controller can always straighten out)."""
        turn = self._map(gait).offset_for_turn(-self.bias, gait.direction)
        straight = replace(gait, offset=turn)
        poses = []
        step = self._cycle_motion(self._commands[-1], gait)
        for cycle in range(cycles):
            pose = se2.compose(pose, step)
            poses.append(pose)
            step = self._cycle_motion(gait if cycle == 0 else straight, straight)
        return np.array(poses)

    def _patrol(
        self, predicted: np.ndarray
    ) -> tuple[SteeringCommand, str, tuple[float, ...], float]:
        direction = self._commands[-1].direction
        travel = self._travel(predicted[2], direction)
        heading = 0.0 if math.cos(travel) >= 0.0 else math.pi  # along the long axis
        centre = self.pool.width / 2.0 if self.pool else predicted[1]
        heading += math.copysign(
            min(0.3, abs(centre - predicted[1]) * 2.0), (centre - predicted[1]) * math.cos(heading)
        )
        gait, error = self._turn_gait(predicted, heading, direction)
        return gait, 'stay in pool', (heading,), error

    def _guard(
        self, predicted: np.ndarray, gait: SteeringCommand, mode: str
    ) -> tuple[SteeringCommand, str]:
        """Keep the chosen gait unless its rollout brings the footprint within the margin of
        a wall; then the candidate nearest to it in turn that stays clear."""
        poses = self._rollout(predicted, gait, LOOKAHEAD_CYCLES)
        if min(self.clearance(pose) for pose in poses) >= self.pool.margin * GUARD_FACTOR:
            return gait, mode
        wanted = self._cycle_motion(gait, gait)

        def cost(candidate: SteeringCommand, _poses: np.ndarray) -> float:
            turn = self._cycle_motion(candidate, candidate)
            travel = se2.wrap(
                self._travel(0.0, candidate.direction) - self._travel(0.0, gait.direction)
            )
            return abs(turn[2] - wanted[2]) + abs(travel)

        return self._search(predicted, cost, True), f'{mode} (wall)'
