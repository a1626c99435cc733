"""The steering node's core: when to decide, on which pose, and what goes out.

Each new gait on the setpoints gets a SteeringController (a 3-link harmonic gait the joint
limits leave room to steer), or the reason it is not steered. At each cycle boundary of the
running gait (the setpoints' cycle index steps) the first valid measured pose stamped at or
after the boundary plus the servos' lag is the one the controller decides on; its gait is
the modulation of the cycle after the one starting. A boundary with no such pose within the
state timeout, or overtaken by the next boundary, holds the gait (said and counted). A
reached goal ramps the gait out, after which goals are refused. Pure: times are integer
nanoseconds of the caller's clock (as ROS stamps are, so a pose stamped exactly at the
boundary counts), passed in.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from enum import IntEnum
from typing import Any

from swimmer_model.config.gait_limits import steering_offset
from swimmer_model.config.robot import RobotConfig
from swimmer_model.config.schema import ConfigError
from swimmer_model.control.cycle_map import CycleMap, SteeringCommand
from swimmer_model.control.goals import GoalConfig, parse_goal
from swimmer_model.control.log import Log
from swimmer_model.control.steering_controller import Decision, Pool, StayInPool, SteeringController
from swimmer_model.gaits.values import GaitRefused, GaitSpec, GaitState, Modulation
from swimmer_model.supervisor_lines import GOAL_REACHED
from swimmer_model.units import NS_PER_S

REFUSED = 'refused: this session does not take steering goals from outside'
STOPPED = 'refused: the goal was reached and the gait is ramping out'
Pose = tuple[float, float, float]


class Level(IntEnum):
    """Matches diagnostic_msgs/DiagnosticStatus's levels."""

    OK = 0
    WARN = 1
    ERROR = 2


@dataclass(frozen=True)
class Status:
    """One decision or hold, as swimmer_msgs/SteeringStatus carries it."""

    gait_id: str
    cycle: int
    goal: str
    stamp: int  # [ns] the boundary (a hold: when it was held)
    held: bool = False
    mode: str = ''
    pose: Pose | None = None
    decision: Decision | None = None
    modulation: Modulation | None = None


@dataclass(frozen=True)
class Output:
    """What one input sends: the modulation (then) the status, either None."""

    modulation: Modulation | None = None
    status: Status | None = None


NOTHING = Output()


@dataclass(frozen=True)
class Health:
    """The node's /diagnostics status."""

    level: Level
    message: str
    values: dict[str, Any]


class SteeringLoop:
    """Cycle-boundary steering of the setpoints' gait toward goal_config (None: hold the
    heading the gait starts with), max_offset [rad], approach_amplitude [rad] (0: off),
    servo_lag [s] and state_timeout [s] as the steering node's parameters say."""

    def __init__(
        self,
        robot: RobotConfig,
        pool: Pool | None,
        goal_config: GoalConfig | None,
        values: Mapping[str, Any],
        log: Log,
        on_status: Callable[[str, str], None] = lambda event, value: None,
    ) -> None:
        """on_status: the supervisor's status events (supervisor_lines): a goal reached."""
        self.robot, self.pool, self.goal_config, self.log = robot, pool, goal_config, log
        self.on_status = on_status
        self.max_offset = values['max_offset']
        self.approach = values['approach_amplitude']
        self.lag = round(values['servo_lag'] * NS_PER_S)  # [ns]
        self.state_timeout = values['state_timeout']
        self.allow_external = values['allow_external_commands']
        self.controller: SteeringController | None = None
        self.gait_id = ''
        self.gait_note = ''  # why the current gait is not steered, if it is not
        self.cycle = -1
        self.start_pose: Pose | None = None  # first steered boundary
        self.pending: tuple[int, int] | None = None  # (cycle, boundary stamp [ns])
        self.stopped = False
        self.last: Status | None = None
        self.decisions = self.held = self.refused_goals = self.errors = 0

    def goal_text(self) -> str:
        return self.goal_config.text() if self.goal_config else ''

    # -- the gait ---------------------------------------------------------------------------
    def _setup(self, gait_id: str, cycle: int, spec: GaitSpec | None) -> None:
        """A new gait on the setpoints: a controller for it, or the reason it is not steered."""
        self.gait_id, self.controller, self.pending, self.stopped = gait_id, None, None, False
        self.start_pose = None
        self.cycle = cycle
        if not gait_id:
            self.gait_note = 'idle'
            return
        if spec is None or spec.family != 'harmonic_3link':
            self.gait_note = f'gait {gait_id} is not a 3-link harmonic gait: not steered'
            self.log.warning(self.gait_note)
            return
        try:
            max_offset = steering_offset(spec, self.robot, self.max_offset, self.approach)
            steered = SteeringCommand.of(spec, self.robot.swimmer.n_joints)
            cycle_map = CycleMap(self.robot.swimmer, steered, max_offset)
            approach_map = (
                CycleMap(self.robot.swimmer, replace(steered, amplitude=self.approach), max_offset)
                if self.approach > 0.0
                else None
            )
        except (GaitRefused, ValueError) as error:
            why = f'{error.key}: {error}' if isinstance(error, GaitRefused) else str(error)
            self.gait_note = f'gait {gait_id} not steered: {why}'
            self.log.error(self.gait_note)
            return
        # the goal in force once the start pose is known (_apply_goal)
        self.controller = SteeringController(cycle_map, StayInPool(), self.pool, approach_map)
        self.gait_note = ''
        slow = f', amplitude {self.approach:g} rad near targets' if approach_map else ''
        self.log.info(
            f'steering {gait_id}: offsets within +-{max_offset:.3f} rad, '
            f'turns up to {math.degrees(cycle_map.turn_range()[1]):.2f} deg per cycle{slow}'
        )

    def setpoints(
        self, gait_id: str, cycle: int, state: int, stamp: int, spec: GaitSpec | None, now: int
    ) -> Output:
        """A setpoint (its gait, None for a family the message does not name; stamp [ns]) at
        time now [ns]."""
        if gait_id != self.gait_id:
            self._setup(gait_id, cycle, spec)
            return NOTHING
        if cycle == self.cycle:
            return NOTHING
        self.cycle = cycle
        if self.controller is None or self.stopped or state != GaitState.RUNNING:
            return NOTHING
        out = NOTHING
        if self.pending is not None:  # the last boundary got no pose before this one
            out = self._hold(self.pending[0], 'the next boundary came first', now)
        self.pending = (cycle, stamp + self.lag)
        return out

    def state(self, valid: bool, stamp: int, pose: Pose) -> Output:
        """A measured state: valid, stamp [ns], base-link pose (x, y, beta)."""
        if not valid or not all(math.isfinite(v) for v in pose):
            return NOTHING
        if self.pending is not None and stamp >= self.pending[1]:
            cycle, boundary = self.pending
            self.pending = None
            return self._decide(cycle, boundary, pose)
        return NOTHING

    def timer(self, now: int) -> Output:
        """Time now [ns]: a boundary waiting longer than the state timeout is held."""
        if self.pending is None:
            return NOTHING
        cycle, boundary = self.pending
        if (now - boundary) * 1e-9 > self.state_timeout:  # [ns] to [s]
            self.pending = None
            return self._hold(cycle, f'no valid pose within {self.state_timeout:g} s', now)
        return NOTHING

    # -- decisions --------------------------------------------------------------------------
    def _apply_goal(self) -> None:
        """Give the controller the goal in force (the start pose known)."""
        if self.controller is None or self.start_pose is None:
            return
        config = self.goal_config
        if config is None:  # hold the heading it starts with
            travel = self.start_pose[2] + self.controller.cycle_map.travel_angle()
            config = parse_goal({'mode': 'heading', 'heading': _wrap(travel)}, 'goal')
            self.goal_config = config
            self.log.info(f'goal: {config.text()}')
        self.controller.set_goal(config.goal(self.start_pose))

    def _decide(self, cycle: int, boundary: int, pose: Pose) -> Output:
        controller = self.controller
        if self.start_pose is None:  # the first steered boundary: the start (the shape at a
            self.start_pose = pose  # boundary is the same every cycle, not so the ramp's)
            self._apply_goal()
        try:
            decision = controller.decide(pose)
        except Exception as error:  # never crash the session: hold, say so, count it
            self.errors += 1
            self.log.error(
                f'cycle {cycle}: the controller failed ({type(error).__name__}: {error}); '
                'holding the gait'
            )
            controller.hold()
            return self._status(cycle, boundary, pose, held=True, mode='error')
        self.decisions += 1
        if decision.gait is None:
            modulation = Modulation(self.gait_id, cycle + 1, 0.0, 0.0, 0.0, stop=True)
            self.stopped = True
            self.log.info(f'cycle {cycle}: {decision.mode}; ramping the gait out')
            self.on_status(GOAL_REACHED, decision.mode)
        else:
            gait = decision.gait
            modulation = Modulation(
                self.gait_id,
                cycle + 1,
                float(gait.amplitude),
                float(gait.phase * gait.direction),
                float(gait.offset),
            )
        status = self._status(
            cycle, boundary, pose, mode=decision.mode, decision=decision, modulation=modulation
        ).status
        return Output(modulation, status)

    def _hold(self, cycle: int, why: str, now: int) -> Output:
        """No pose for this boundary: the gait stays as it is; said and counted."""
        self.held += 1
        if self.controller is not None:
            self.controller.hold()
        self.log.warning(
            f'cycle {cycle}: {why} (mocap lost?): holding the gait ({self.held} held so far)'
        )
        return self._status(cycle, now, None, held=True, mode='held')

    def _status(self, cycle: int, stamp: int, pose: Pose | None, **what: Any) -> Output:
        self.last = Status(self.gait_id, cycle, self.goal_text(), stamp, pose=pose, **what)
        return Output(status=self.last)

    # -- the goal service and diagnostics ---------------------------------------------------
    def set_goal(self, text: str) -> tuple[bool, str]:
        """A goal from outside (YAML or JSON text): (accepted, the line saying so)."""
        accepted = False
        if not self.allow_external:
            self.refused_goals += 1
            message = REFUSED
        elif self.stopped:
            self.refused_goals += 1
            message = STOPPED
        else:
            try:
                config = parse_goal(text, 'set_steering_goal', self.pool)
                if config.needs_start and self.start_pose is None and self.controller:
                    config.goal(None)  # says the start is not known yet
                self.goal_config = config
                self._apply_goal()
                accepted, message = True, f'goal: {config.text()}'
            except (ConfigError, ValueError) as error:
                self.refused_goals += 1
                message = f'refused: {error}'
        log = self.log.info if accepted else self.log.warning
        log(f'set_steering_goal: {message}')
        return accepted, message

    def health(self) -> Health:
        last = self.last
        if self.errors:
            level, message = Level.ERROR, f'{self.errors} controller failures'
        elif self.gait_note and self.gait_id:
            level, message = Level.WARN, self.gait_note
        elif last is not None and last.held:
            level, message = Level.WARN, 'holding the gait: no valid pose'
        else:
            level, message = Level.OK, last.mode if last else 'waiting for a gait'
        error, bias = _nan_or(last, 'heading_error'), _nan_or(last, 'bias')
        values = {
            'gait_id': self.gait_id,
            'goal': self.goal_text(),
            'mode': last.mode if last else '',
            'decisions': self.decisions,
            'held_cycles': self.held,
            'refused_goals': self.refused_goals,
            'heading_error_deg': f'{math.degrees(error):.2f}' if last else '',
            'turn_bias_deg_per_cycle': f'{math.degrees(bias):.3f}' if last else '',
        }
        return Health(level, message, values)

    def summary(self) -> str:
        return (
            f'steering: {self.decisions} decisions, {self.held} cycles held, '
            f'{self.refused_goals} goals refused'
        )


def _nan_or(status: Status | None, key: str) -> float:
    """A decision's value of the status (nan without a decision, as SteeringStatus has)."""
    decision = status.decision if status is not None else None
    return float(getattr(decision, key)) if decision is not None else math.nan


def _wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))
