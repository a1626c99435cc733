"""The gait generator's command core: what set_gait, the gait parameters, the autostart gait,
the modulations and the servo lag lead do to its GaitSchedule, and what it says and counts.

A set_gait command sets, stops, pauses or resumes; a gait parameter change is a new gait,
but a frequency alone changes live (the phase continuous). Outside commands are refused
when the session does not allow them. The autostart gait waits until enough subscribers
have matched. Modulations are applied or refused in one line and counted; with the
session's command key (swimmer_model.trust) only those its steering signed are applied (the
others refused, said the first time, then counted; an outsider cannot be told apart by
rclpy, which gives no publisher per message, so every refusal counts against "not signed by
the session"). With lag
compensation each whole running cycle's servo response (control.lag) leads the commands,
and the estimate is kept in the servo lag file for the next session. Pure: times are
seconds of the caller's clock (ROS time in the node), passed in; messages are the node's.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from enum import IntEnum
from pathlib import Path
from typing import Any

import numpy as np

from swimmer_model.config.gait import (
    PER_JOINT,
    GaitConfig,
    GaitContext,
    check_gait,
    refusal,
)
from swimmer_model.config.robot import RobotConfig
from swimmer_model.config.schema import ConfigError, Problem
from swimmer_model.config.servo_lag import ServoLag, load_servo_lag, save_servo_lag
from swimmer_model.control.lag import CycleResponses
from swimmer_model.control.log import Log
from swimmer_model.control.steering_loop import Health, Level
from swimmer_model.gait_generator.schedule import GaitSchedule
from swimmer_model.gaits.values import GaitRefused, GaitSpec, GaitState, Lead, Modulation, Setpoint
from swimmer_model.physics.se2 import wrap
from swimmer_model.supervisor_lines import GAIT_ENDED, GAIT_STARTED
from swimmer_model.trust.command_key import CommandSigner, signer_from_file

GAIT_KEYS = tuple(GaitConfig.model_fields)
PREFIX = {'set_gait': ('gait',), 'parameters': ()}  # key paths of the errors: gait.frequency
REFUSED = 'refused: this session does not take gait commands from outside'
UNSIGNED = 'not signed by the session'
WAITING_LOG_PERIOD = 5.0  # [s] between the lines saying the autostart gait waits


class Command(IntEnum):
    """Matches the COMMAND_ constants of swimmer_msgs/SetGait."""

    SET = 0
    STOP = 1
    PAUSE = 2
    RESUME = 3


def modulation_tag(signer: CommandSigner, modulation: Modulation, stamp_ns: int) -> bytes:
    """The tag of a modulation stamped `stamp_ns` under `signer`'s key."""
    m = modulation
    return signer.modulation_tag(
        stamp_ns, m.gait_id, m.cycle, m.amplitude, m.phase, m.offset, bool(m.stop)
    )


@dataclass(frozen=True)
class Reply:
    """set_gait's answer."""

    accepted: bool
    message: str
    gait_id: str = ''


def gait_from_values(values: Mapping[str, Any]) -> dict:
    """The gait parameters as a gait mapping (the per-joint lists only for the harmonic family:
    otherwise they hold ROS's placeholder)."""
    gait = {key: values[key] for key in GAIT_KEYS}
    for key in PER_JOINT:
        gait[key] = [float(v) for v in gait[key]]  # ROS gives array('d')
        if gait['family'] != 'harmonic':
            gait.pop(key)
    return gait


class GaitCommands:
    """The gait generator's behaviour on its parameter values (GaitGeneratorParams and the
    gait's GaitConfig keys), the robot with the limits in force and a log.

    ConfigError from the constructor: the autostart gait is refused; CommandKeyError (a
    ValueError): the command key file cannot be used."""

    def __init__(
        self,
        robot: RobotConfig,
        values: Mapping[str, Any],
        log: Log,
        on_status: Callable[[str, str], None] = lambda event, value: None,
    ) -> None:
        """on_status: the supervisor's status events (swimmer_model.supervisor_lines), a gait's
        start and end."""
        self.robot = robot
        self.values = dict(values)
        self.log = log
        self.on_status = on_status
        bandwidth = values['servo_bandwidth'] or None
        self.context = GaitContext(robot, values['rate'], bandwidth)
        self.schedule = GaitSchedule(robot, source=values['source'])
        self.signer = signer_from_file(values['command_key_file'])
        self.refused_commands = self.modulations = self.refused_modulations = 0
        self.unsigned_modulations = 0
        self.published = 0
        self.last_gait_id = ''
        self.pending_start: GaitSpec | None = None
        self._waiting_said: float | None = None  # when the autostart wait was last said
        if values['autostart']:
            self.pending_start = self.checked(gait_from_values(values), 'parameters')
        self.lag = CycleResponses() if values['lag_compensation'] else None
        self.lag_refused = 0
        self.lead_frequency = 0.0  # [Hz] of the gait the estimate comes from

    def checked(self, gait: Mapping[str, Any], source: str) -> GaitSpec:
        """The gait checked by the session file's rules (swimmer_model.config.gait)."""
        return check_gait(gait, self.context, source, prefix=PREFIX[source])

    # -- the setpoint stream ----------------------------------------------------------------
    def tick(self, now: float, subscribers: Callable[[], int]) -> Setpoint:
        """The setpoint for time now [s]: the autostart gait started once subscribers() has
        reached autostart_subscribers, the lag estimate fed, the end of a gait said."""
        if self.pending_start is not None:
            self._start_when_subscribed(now, subscribers())
        point = self.schedule.step(now)
        self.published += 1
        if self.lag is not None and point.spec is not None:
            estimate = self.lag.command(
                now,
                point.position,
                point.gait_id,
                point.cycle,
                point.state == GaitState.RUNNING,
                point.spec.frequency,
            )
            if estimate is not None:
                self.lead_frequency = point.spec.frequency
                self.set_lead(
                    Lead(tuple(estimate.lag.tolist()), tuple(estimate.ratio.tolist())),
                    f'{self.lag.estimator.windows} cycles measured',
                )
        if point.gait_id != self.last_gait_id:
            if self.last_gait_id and not point.gait_id:
                self.log.info(f'ended {self.last_gait_id}')
                self.on_status(GAIT_ENDED, self.last_gait_id)
            self.last_gait_id = point.gait_id
        return point

    def _start_when_subscribed(self, now: float, subscribers: int) -> None:
        wanted = self.values['autostart_subscribers']
        if subscribers < wanted:
            if self._waiting_said is None or now - self._waiting_said >= WAITING_LOG_PERIOD:
                self._waiting_said = now
                self.log.info(f'waiting for {wanted} subscribers to start the gait')
            return
        gait_id = self.schedule.start(self.pending_start)
        self.pending_start = None
        self.log.info(f'started {gait_id}')
        self.on_status(GAIT_STARTED, gait_id)

    # -- commands ---------------------------------------------------------------------------
    def set_parameters(self, changed: Mapping[str, Any]) -> str | None:
        """Parameter changes: None when taken (or no gait key among them), else the reason
        they are refused (nothing changed)."""
        changed = {key: value for key, value in changed.items() if key in GAIT_KEYS}
        if not changed:
            return None
        if not self.values['allow_external_commands']:
            self.refused_commands += 1
            return REFUSED
        values = {**self.values, **changed}
        try:
            spec = self.checked(gait_from_values(values), 'parameters')
            if set(changed) == {'frequency'}:
                self.schedule.set_frequency(spec.frequency)
            else:
                gait_id = self.schedule.start(spec)
                self.pending_start = None  # an explicit gait replaces the autostart one
                self.log.info(f'parameters changed: {gait_id} follows')
        except GaitRefused as error:
            return str(refusal(error, 'parameters', PREFIX['parameters']))
        except ConfigError as error:
            return str(error)
        self.values = values
        return None

    def set_gait(self, command: int, gait: Mapping[str, Any]) -> Reply:
        """A set_gait request: command (Command) and, for SET, the gait mapping."""
        if not self.values['allow_external_commands']:
            self.refused_commands += 1
            self.log.warning(f'set_gait: {REFUSED}')
            return Reply(False, REFUSED)
        gait_id = ''
        try:
            if command == Command.SET:
                gait_id = self.schedule.start(self.checked(gait, 'set_gait'))
                self.pending_start = None
                message = f'{gait_id} accepted'
            elif command == Command.STOP:  # wins over a pending switch and the autostart
                self.schedule.stop()
                self.pending_start = None
                message = 'ramping out to the neutral shape'
            elif command in (Command.PAUSE, Command.RESUME):
                self.schedule.pause(command == Command.PAUSE)
                message = 'paused' if command == Command.PAUSE else 'resumed'
            else:
                problem = f'{command} is not a command'
                allowed = '0 set, 1 stop, 2 pause, 3 resume'
                raise ConfigError([Problem('set_gait', None, 'command', problem, allowed)])
            reply = Reply(True, message, gait_id)
        except GaitRefused as error:
            reply = Reply(False, str(refusal(error, 'set_gait', PREFIX['set_gait'])))
        except ConfigError as error:
            reply = Reply(False, str(error))
        self.log.info(f'set_gait: {reply.message}')
        return reply

    def modulate(self, modulation: Modulation, stamp_ns: int = 0, tag: bytes = b'') -> None:
        """A per-cycle modulation of the running gait, stamped `stamp_ns` with its `tag`:
        applied, or refused in one line (with a key, unsigned ones said the first time)."""
        if self.signer is not None and not self.signer.matches(
            tag, modulation_tag(self.signer, modulation, stamp_ns)
        ):
            self.refused_modulations += 1
            self.unsigned_modulations += 1
            if self.unsigned_modulations == 1:
                self.log.warning(
                    f'modulation refused: {UNSIGNED}; further ones only counted '
                    '(refused_modulations)'
                )
            return
        try:
            spec = self.schedule.modulate(modulation)
        except GaitRefused as error:
            self.refused_modulations += 1
            self.log.warning(
                f'modulation refused ({self.refused_modulations} so far): {error}'
                + (f'; allowed: {error.allowed}' if error.allowed else '')
            )
            return
        self.modulations += 1
        what = (
            'ramping out'
            if modulation.stop
            else f'amplitude {spec.amplitude:.3f}, phase {spec.phase:.3f}, '
            f'offset {spec.offset:.3f} rad'
        )
        self.log.debug(f'cycle {modulation.cycle} of {modulation.gait_id}: {what}')
        if modulation.stop:
            self.log.info(f'stop from cycle {modulation.cycle} of {modulation.gait_id}')

    # -- servo lag compensation -------------------------------------------------------------
    def start_lead(self) -> None:
        """With lag compensation, the lead of this robot's servo lag file, if it has one;
        ConfigError or ValueError when the file is not one for this robot."""
        path = self.values['servo_lag_file']
        if self.lag is None:
            return
        if not path or not Path(path).exists():
            self.log.info('servo lag: no file yet, measured from the first cycles')
            return
        stored = load_servo_lag(path)
        if stored.joints != list(self.robot.joint_names):
            raise ValueError(
                f'{path}: servo lag of joints {stored.joints}, not {list(self.robot.joint_names)}'
            )
        self.set_lead(Lead(tuple(stored.lag), tuple(stored.ratio)), f'from {path}')

    def set_lead(self, lead: Lead, source: str) -> None:
        """Lead the commands by `lead`, or refuse it in one line (counted)."""
        try:
            self.schedule.set_lead(lead)
        except GaitRefused as error:
            self.lag_refused += 1
            self.log.warning(f'servo lag lead refused ({source}): {error}')
            return
        lags = ', '.join(f'{1e3 * v:.1f}' for v in lead.lag)
        ratios = ', '.join(f'{v:.3f}' for v in lead.ratio)
        self.log.info(f'servo lag lead {lags} ms, ratio {ratios} ({source})')

    def measure(self, t: float, latency: float, yaws: Sequence[float]) -> None:
        """A state's raw link yaws [rad] (nan: not seen), stamped t [s] and `latency` [s]
        after the exposure: the joint angles at the exposure's time (raw, not smoothed:
        smoothing would add its own delay)."""
        if self.lag is not None and len(yaws) == self.robot.swimmer.n_links:
            latency = latency if math.isfinite(latency) and latency > 0 else 0.0
            self.lag.measure(t - latency, wrap(np.diff(yaws)))

    def save_servo_lag(self) -> str | None:
        """The estimate into the robot's servo lag file, for the next session; the line
        saying so (None: nothing to save)."""
        path = self.values['servo_lag_file']
        estimator = None if self.lag is None else self.lag.estimator
        if not path or estimator is None or not estimator.windows:
            return None
        lag = ServoLag(
            joints=list(self.robot.joint_names),
            lag=estimator.lag.tolist(),
            ratio=estimator.ratio.tolist(),
            frequency=self.lead_frequency,
            windows=estimator.windows,
        )
        try:
            save_servo_lag(path, lag)
        except OSError as error:
            return f'gait_generator: servo lag not saved to {path}: {error}'
        return f'gait_generator: servo lag of {estimator.windows} cycles saved to {path}'

    def health(self) -> Health:
        """The /diagnostics status: WARN while modulations not signed by the session came."""
        values = {
            'published': self.published,
            'refused_commands': self.refused_commands,
            'modulations': self.modulations,
            'refused_modulations': self.refused_modulations,
            'unsigned_modulations': self.unsigned_modulations,
        }
        if self.unsigned_modulations:
            message = f'refusing modulations {UNSIGNED} ({self.unsigned_modulations} so far)'
            return Health(Level.WARN, message, values)
        return Health(Level.OK, 'publishing setpoints', values)

    def summary(self, topic: str) -> str:
        """The last line: what was published on topic, refused and applied."""
        refused = f', refused {self.refused_commands} commands' if self.refused_commands else ''
        if self.modulations or self.refused_modulations:
            refused += (
                f', applied {self.modulations} modulations, refused {self.refused_modulations}'
            )
        return f'gait_generator: published {self.published} messages on {topic}' + refused
