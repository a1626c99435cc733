"""The model node's core: the perfect-fluid prediction next to the measured motion, live.

Measured samples (time, body pose, joint angles and rates, validity) go in one at a time.
Two predictions come out: one re-anchored at the measured pose at the start of each gait
cycle (so its error is the model's error over one cycle) and one open-loop from the
trial's start. At each cycle boundary a summary gives the measured and predicted net
motion over the cycle in the body frame at its start. Invalid samples are flagged and not
integrated through; a gap longer than MAX_GAP re-anchors the cycle prediction.

States and setpoints come on two topics whose callbacks may run in either order. A state is
processed once a setpoint at or after its time has arrived (or SETPOINT_WAIT later without
one), so its cycle is known: live and replayed runs give the same predictions. Pure Python.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from swimmer_model.analysis.cycle_boundaries import CycleBoundaries
from swimmer_model.physics import se2
from swimmer_model.physics.geometry import Swimmer
from swimmer_model.physics.simulate import PoseIntegrator

MAX_GAP = 0.25  # [s] of invalid samples after which integrating across the gap is not trusted
SETPOINT_WAIT = 0.2  # [s] a state waits at most for the setpoints that cover its time


@dataclass(frozen=True)
class Sample:
    """One measured swimmer state."""

    t: float  # [s]
    pose: np.ndarray  # measured body pose (x, y, beta) [m, m, rad]
    theta: np.ndarray  # joint angles [rad]
    theta_dot: np.ndarray  # joint rates [rad/s]
    valid: bool
    key: object = None  # the caller's handle (e.g. the message header), given back


@dataclass(frozen=True)
class Prediction:
    """The model's answer for one sample."""

    t: float
    cycle: int
    measured: np.ndarray  # (x, y, beta)
    predicted: np.ndarray  # re-anchored at each cycle start
    open_loop: np.ndarray  # from the trial's start
    valid: bool
    key: object = None  # the sample's key

    @property
    def error(self) -> np.ndarray:
        """predicted - measured, the angle wrapped to [-pi, pi)."""
        diff = self.predicted - self.measured
        diff[2] = se2.wrap(diff[2])
        return diff


@dataclass(frozen=True)
class CycleResult:
    """Net motion over one cycle, in the body frame at the cycle's start."""

    cycle: int
    gait_id: str
    start: float  # [s]
    end: float  # [s]
    measured: np.ndarray  # (dx, dy, dbeta)
    predicted: np.ndarray  # (dx, dy, dbeta)
    samples: int
    invalid_samples: int


Result = tuple[Prediction | None, CycleResult | None]


@dataclass
class _Cycle:
    index: int
    gait_id: str
    start: float
    start_pose: np.ndarray
    samples: int = 0
    invalid: int = 0


@dataclass
class LivePrediction:
    """Feed `add_setpoint` from the setpoints and `add_state` from the measured states."""

    swimmer: Swimmer
    boundaries: CycleBoundaries = field(default_factory=CycleBoundaries)
    _cycle: _Cycle | None = None
    _cycle_model: PoseIntegrator | None = None
    _open_loop: PoseIntegrator | None = None
    _last_valid: float | None = None
    _pending: deque[Sample] = field(default_factory=deque)
    _setpoint_time: float = -np.inf

    def add_setpoint(self, stamp: float, phase: float, cycle: int, gait_id: str) -> list[Result]:
        """A setpoint arrived: its cycle boundary, and the states it lets through."""
        self.boundaries.add(stamp, phase, cycle, gait_id)
        self._setpoint_time = max(self._setpoint_time, stamp)
        return self._drain()

    def add_state(self, sample: Sample) -> list[Result]:
        """A measured state arrived: the results of every state that can now be processed."""
        self._pending.append(sample)
        return self._drain()

    def _drain(self) -> list[Result]:
        results = []
        newest = self._pending[-1].t if self._pending else -np.inf
        while self._pending and (
            self._pending[0].t <= self._setpoint_time or newest - self._pending[0].t > SETPOINT_WAIT
        ):
            results.append(self.update(self._pending.popleft()))
        return results

    def update(self, sample: Sample) -> Result:
        """Process one sample: its prediction (None before the first valid one) and the
        summary of the cycle it closed, if any."""
        if sample.valid and self._last_valid is not None and sample.t <= self._last_valid:
            return None, None  # a repeated (or older) stamp: no interval to integrate
        current = self.boundaries.at(sample.t)
        finished = None
        if sample.valid and self._open_loop is None:
            self._start(sample, current)
        if self._open_loop is None:
            return None, None
        cycle = self._cycle
        # A boundary closes the cycle at the first valid sample of the next one.
        if sample.valid and current is not None and current != (cycle.index, cycle.gait_id):
            finished = self._finish(sample)
            if not finished.gait_id:
                finished = None  # the time before any gait ran: no cycle to summarise
            if current[1] != cycle.gait_id:
                self._start(sample, current)
            else:
                self._cycle = _Cycle(current[0], current[1], sample.t, sample.pose.copy())
                self._cycle_model.reset(sample.pose)
            cycle = self._cycle
        cycle.samples += 1
        if not sample.valid:
            cycle.invalid += 1
        elif self._last_valid is not None and sample.t - self._last_valid > MAX_GAP:
            self._cycle_model.reset(sample.pose, keep_sample=False)
            self._cycle_model.step(sample.t, sample.theta, sample.theta_dot)
            self._open_loop.step(sample.t, sample.theta, sample.theta_dot)
            self._last_valid = sample.t
        elif sample.t > self._last_valid:
            self._cycle_model.step(sample.t, sample.theta, sample.theta_dot)
            self._open_loop.step(sample.t, sample.theta, sample.theta_dot)
            self._last_valid = sample.t
        prediction = Prediction(
            sample.t,
            cycle.index,
            sample.pose.copy(),
            self._cycle_model.pose,
            self._open_loop.pose,
            sample.valid,
            sample.key,
        )
        return prediction, finished

    def _start(self, sample: Sample, current: tuple[int, str] | None) -> None:
        """Anchor both predictions at a valid sample: the trial's start."""
        index, gait_id = current if current is not None else (0, '')
        self._cycle = _Cycle(index, gait_id, sample.t, sample.pose.copy())
        self._cycle_model = PoseIntegrator(self.swimmer, sample.pose)
        self._open_loop = PoseIntegrator(self.swimmer, sample.pose)
        for model in (self._cycle_model, self._open_loop):
            model.step(sample.t, sample.theta, sample.theta_dot)
        self._last_valid = sample.t

    def _finish(self, sample: Sample) -> CycleResult:
        """Close the current cycle at this (valid) sample, which starts the next one."""
        cycle = self._cycle
        self._cycle_model.step(sample.t, sample.theta, sample.theta_dot)
        self._open_loop.step(sample.t, sample.theta, sample.theta_dot)
        self._last_valid = sample.t
        start_inverse = se2.inverse(cycle.start_pose)
        measured = se2.compose(start_inverse, sample.pose)
        measured[2] = se2.wrap(measured[2])  # the measured heading may be wrapped, the model's not
        predicted = se2.compose(start_inverse, self._cycle_model.pose)
        return CycleResult(
            cycle.index,
            cycle.gait_id,
            cycle.start,
            sample.t,
            measured,
            predicted,
            cycle.samples,
            cycle.invalid,
        )
