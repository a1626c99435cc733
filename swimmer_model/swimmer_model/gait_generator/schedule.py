"""The gait generator's core: which gait runs, where in its cycle, ramps, stop and pause.

The schedule keeps its own gait phase s [rad] and advances it by 2*pi*f*dt each step, so a
frequency change keeps the phase (and the joint angles) continuous. The shape is a library
gait at unit angular frequency wrapped in an `AmplitudeRamp`, evaluated at s: ramps in and
out last whole cycles whatever the frequency. A new gait while one runs waits until the
current one has ramped out to the neutral shape, so the joints never jump. A stop always
wins: whatever runs, waits, is paused or modulated, it ramps out to the neutral shape from
the next cycle boundary (or sooner, if a ramp out is due sooner) and nothing follows it.

A running 3-link harmonic gait can be modulated per cycle (`modulate`: amplitude, phase and
offset from a given cycle on, the steering controller's output): the shape becomes a
`ModulatedHarmonic`, which blends to the new parameters over that cycle, so the joint angles
and rates stay continuous. A modulation for the current or a past cycle, another gait,
non-finite values or beyond the joint or rate limits (checked on the ramped, blended gait
exactly as it would be commanded) is refused whole: a gait is never distorted. Pure Python.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field, replace

import numpy as np

from swimmer_model.config.gait_limits import CHECK_SAMPLES_PER_CYCLE, check_feasible, check_limits
from swimmer_model.config.robot import RobotConfig
from swimmer_model.gaits.families import AmplitudeRamp
from swimmer_model.gaits.modulated import ModulatedHarmonic
from swimmer_model.gaits.values import (
    MODULATED_FAMILIES,
    TWO_PI,
    GaitRefused,
    GaitSpec,
    GaitState,
    Lead,
    Modulation,
    Setpoint,
)

MAX_STEP = 0.5  # [s]: a longer gap between steps (a stalled clock) is not followed
MAX_LEAD = 0.25  # [s] the longest servo lag a lead cancels
RATIO_RANGE = (0.5, 2.0)  # servo amplitude ratios a lead divides by


@dataclass
class _Active:
    spec: GaitSpec
    gait: AmplitudeRamp
    gait_id: str
    s: float = 0.0  # gait phase [rad], unbounded
    paused: bool = False
    stopping: bool = False
    modulated: list[tuple[int, GaitSpec]] = field(default_factory=list)  # (first cycle, spec)

    def spec_of(self, cycle: int) -> GaitSpec:
        """The gait's parameters that cycle `cycle` ends with (modulations included)."""
        spec = self.spec
        for first, modulated in self.modulated:
            if first > cycle:
                break
            spec = modulated
        return spec


def modulation_spec(spec: GaitSpec, modulation: Modulation) -> GaitSpec:
    return replace(
        spec,
        amplitude=float(modulation.amplitude),
        phase=float(modulation.phase),
        offset=float(modulation.offset),
    )


@dataclass
class GaitSchedule:
    """Steps the active gait in time; commands start, stop, pause, resume, set_frequency.

    Gait ids are '<family>-<n>', or '<source>/<family>-<n>' with a `source` (a session's run
    id), so a driver can tell its session's gaits from anyone else's."""

    robot: RobotConfig
    source: str = ''
    _active: _Active | None = None
    _pending: _Active | None = None
    _last_time: float | None = None
    _last_cycle: int = 0
    _count: int = 0
    lead: Lead | None = None  # the servos' response the commands cancel (set_lead)
    _neutral: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self._neutral = np.zeros(self.robot.swimmer.n_joints)

    def start(self, spec: GaitSpec) -> str:
        """Check and start spec (after the current gait ramps out); return its gait id."""
        gait = check_feasible(spec, self.robot, self.lead)
        self._count += 1
        prefix = f'{self.source}/' if self.source else ''
        entry = _Active(spec, gait, f'{prefix}{spec.family}-{self._count}')
        if self._active is None:
            self._active = entry
        else:
            self._ramp_out(self._active, self._active.s)
            self._pending = entry
        return entry.gait_id

    def stop(self) -> None:
        """Ramp out to the neutral shape from the next whole-cycle boundary (or sooner, when
        a ramp out is under way or due), paused or not; a pending gait is dropped. STOP always
        wins: nothing runs after it but a new start."""
        self._pending = None
        if self._active is not None:
            self._ramp_out(self._active, self._active.s)

    @staticmethod
    def _ramp_out(active: _Active, s: float) -> None:
        """Ramp active out from the first cycle boundary at or after phase s [rad], unless
        its ramp out ends sooner already; a pause is lifted, so the ramp out runs."""
        stopped = active.gait.stopped_at(s)
        if stopped.duration < active.gait.duration:
            active.gait = stopped
        active.stopping, active.paused = True, False

    def modulate(self, modulation: Modulation) -> GaitSpec:
        """Run the active gait with the modulation's parameters from its cycle on (blended
        over that cycle); with `stop`, ramp out to the neutral shape from that cycle instead.
        Returns the gait the modulated cycle ends with; GaitRefused (nothing changed) when the
        modulation is not for the running gait, for the current or a past cycle, not finite,
        or beyond the joint or rate limits."""
        active = self._active
        if active is None or active.gait_id != modulation.gait_id:
            running = active.gait_id if active is not None else 'none'
            raise GaitRefused(
                f'for gait {modulation.gait_id!r}, the running gait is {running!r}',
                'gait_id',
                'the gait_id of the current setpoints',
            )
        if active.spec.family not in MODULATED_FAMILIES:
            raise GaitRefused(
                f'gait {active.gait_id} is of family {active.spec.family}, not modulated',
                'family',
                ', '.join(MODULATED_FAMILIES),
            )
        values = (modulation.amplitude, modulation.phase, modulation.offset)
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values):
            raise GaitRefused(
                f'amplitude, phase and offset must be finite, got {values}',
                'amplitude',
                'finite numbers [rad]',
            )
        current = int(active.s // TWO_PI)
        if modulation.cycle <= current:
            raise GaitRefused(
                f'for cycle {modulation.cycle}, but cycle {current} is already running',
                'cycle',
                f'>= {current + 1}',
            )
        last = active.modulated[-1][0] if active.modulated else -1
        if modulation.cycle < last:
            raise GaitRefused(
                f'for cycle {modulation.cycle}, before cycle {last} already modulated',
                'cycle',
                f'>= {last}',
            )
        if modulation.stop:  # the ramp out begins at the modulation's cycle, or sooner
            self._ramp_out(active, TWO_PI * modulation.cycle)
            return active.spec_of(current)
        if modulation.amplitude < 0.0:
            raise GaitRefused(
                f'amplitude {modulation.amplitude} is negative', 'amplitude', '>= 0 rad'
            )
        spec = modulation_spec(active.spec, modulation)
        shape = active.gait.gait
        trial = (
            copy.deepcopy(shape)
            if isinstance(shape, ModulatedHarmonic)
            else ModulatedHarmonic(active.spec_of(current).coefficients(), 1.0)
        )
        trial.set_cycle(modulation.cycle, spec.coefficients())
        ramp = active.gait
        ramped = AmplitudeRamp(trial, ramp.ramp_cycles, ramp.hold_cycles, ramp.neutral)
        # The blend cycle and the first cycle at the new parameters, as they will be commanded.
        start = TWO_PI * modulation.cycle
        s = np.linspace(start, start + 2 * TWO_PI, 2 * CHECK_SAMPLES_PER_CYCLE, endpoint=False)
        check_limits(ramped, s, active.spec.frequency, self.robot, spec.family)
        active.gait = ramped
        active.modulated = [(c, m) for c, m in active.modulated if c < modulation.cycle]
        active.modulated.append((int(modulation.cycle), spec))
        return spec

    def pause(self, paused: bool = True) -> None:
        """Freeze (or continue) the phase; the shape is held."""
        if self._active is not None:
            self._active.paused = paused

    def set_frequency(self, frequency: float) -> None:
        """Change the frequency now; the phase stays continuous."""
        if not (math.isfinite(frequency) and frequency > 0):
            raise GaitRefused(f'frequency must be positive and finite, got {frequency}')
        for entry in (self._active, self._pending):
            if entry is not None:
                check_feasible(replace(entry.spec, frequency=frequency), self.robot, self.lead)
        for entry in (self._active, self._pending):
            if entry is not None:
                entry.spec = replace(entry.spec, frequency=frequency)

    def set_lead(self, lead: Lead | None) -> None:
        """Lead the commands from now on to cancel the servos' response (None: no lead);
        GaitRefused, nothing changed, when it is out of range or would lead the gaits in
        hand beyond the joint or rate limits."""
        if lead is not None:
            n = self.robot.swimmer.n_joints
            lag, ratio = np.asarray(lead.lag, dtype=float), np.asarray(lead.ratio, dtype=float)
            if lag.shape != (n,) or ratio.shape != (n,):
                raise GaitRefused(f'a lead needs {n} lags and {n} ratios', 'lag')
            if not (np.all(np.abs(lag) <= MAX_LEAD) and np.all(np.isfinite(lag))):
                raise GaitRefused(f'lags {lag.tolist()} s: beyond +-{MAX_LEAD} s', 'lag')
            low, high = RATIO_RANGE
            if not (np.all(ratio >= low) and np.all(ratio <= high)):
                raise GaitRefused(f'ratios {ratio.tolist()}: outside [{low}, {high}]', 'ratio')
            for entry in (self._active, self._pending):
                if entry is not None:
                    check_feasible(entry.spec_of(int(entry.s // TWO_PI)), self.robot, lead)
        self.lead = lead

    def step(self, now: float) -> Setpoint:
        """Advance to time now [s] (ROS time) and return the setpoint for it."""
        dt = 0.0 if self._last_time is None else now - self._last_time
        self._last_time = now
        dt = min(max(dt, 0.0), MAX_STEP)
        active = self._active
        if active is not None and not active.paused:
            active.s += TWO_PI * active.spec.frequency * dt
            if active.s >= active.gait.duration:  # unit angular frequency: s is gait time
                self._active, self._pending = self._pending, None
                active = self._active
        if active is None:
            return Setpoint(
                self._neutral.copy(),
                np.zeros_like(self._neutral),
                0.0,
                self._last_cycle,
                GaitState.IDLE,
                '',
            )
        s = active.s
        cycle = int(s // TWO_PI)
        self._last_cycle = cycle
        omega = 0.0 if active.paused else TWO_PI * active.spec.frequency
        gait = (
            active.gait if self.lead is None else self.lead.led(active.gait, active.spec.frequency)
        )
        return Setpoint(
            gait.theta(s),
            gait.theta_dot(s) * omega,
            s % TWO_PI,
            cycle,
            self._state(active),
            active.gait_id,
            active.spec_of(cycle) if active.modulated else active.spec,
        )

    @staticmethod
    def _state(active: _Active) -> GaitState:
        if active.paused:
            return GaitState.PAUSED
        cycles = active.s / TWO_PI
        ramp = active.gait.ramp_cycles
        end = active.gait.duration / TWO_PI
        if cycles < ramp:
            return GaitState.RAMP_IN
        if cycles >= end - ramp:
            return GaitState.RAMP_OUT
        return GaitState.RUNNING
