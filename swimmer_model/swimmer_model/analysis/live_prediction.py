"""The model node's core: the perfect-fluid prediction next to the measured motion, live.

Measured samples (time, body pose, joint angles and rates, validity) go in one at a time and
every one gets a prediction. Two predictions: one re-anchored at the measured pose at the
first valid sample of each gait cycle (its error is the model's error over one cycle) and
one open-loop from the trial's start. Invalid samples are not integrated through: a gap up
to MAX_GAP is bridged along the cubic through the joint angles on both sides (so the first
valid sample after a gap waits for the next one); a longer gap ends the cycle prediction
(invalid until the next cycle) and re-anchors the open-loop one, which reports when.

Each finished cycle is summarised by analysis.cycles, the same code the run report uses:
boundaries from the setpoint phases, the measured pose there interpolated, usable or
excluded with the reason, quality counts. A summary waits for two valid samples after the
cycle's end (through a mocap outage, until it ends).

States and setpoints come on two topics whose callbacks may run in either order. A state is
processed once a setpoint at or after its time has arrived (or SETPOINT_WAIT later without
one), so its cycle is known: live and replayed runs give the same predictions. At the stop
(`stop`), the states still waiting get the setpoints that come meanwhile before they are
flushed. Pure Python: times are the messages' stamps, the stop's clock and sleep are given.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from swimmer_model.analysis import cycles as cyc
from swimmer_model.analysis.cycle_boundaries import CycleBoundaries, CycleInfo
from swimmer_model.physics import se2
from swimmer_model.physics.geometry import Swimmer
from swimmer_model.physics.simulate import PoseIntegrator, interval_increments

MAX_GAP = cyc.MAX_GAP
SETPOINT_WAIT = 0.2  # [s] a state waits at most for the setpoints (or the samples) it needs
PERIOD_WINDOW = 64  # intervals over which the nominal sample period is the median
NAN_POSE = np.full(3, math.nan)
SOURCE_WAIT = 1.0  # [s] at the stop, the longest wait for the setpoints the last states need
SOURCE_POLL = 0.01  # [s] between looks at what has come meanwhile


@dataclass(frozen=True)
class MeasuredState:
    """One measured swimmer state as the model takes it (a row of cycles.MeasuredRun)."""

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
    cycle: int  # the generator's cycle counter, -1 before the first setpoint
    measured: np.ndarray  # (x, y, beta)
    predicted: np.ndarray  # re-anchored at each cycle start; NaN when not valid
    open_loop: np.ndarray  # from the trial's start (or its last re-anchoring)
    valid: bool  # the sample's own validity
    predicted_valid: bool  # False before the first valid sample and after a too long gap
    open_loop_anchor: float  # [s] when the open-loop prediction was last anchored (NaN: never)
    key: object = None  # the sample's key

    @property
    def error(self) -> np.ndarray:
        """predicted - measured, the angle wrapped to [-pi, pi)."""
        diff = self.predicted - self.measured
        diff[2] = se2.wrap(diff[2])
        return diff


@dataclass(frozen=True)
class CycleResult:
    """A finished cycle, as the run report would analyse it."""

    cycle: cyc.Cycle
    info: CycleInfo  # what its setpoints said (gait, states)
    predicted: np.ndarray  # (dx, dy, dbeta) in the body frame at its start; NaN if invalid


Result = tuple[Prediction | None, CycleResult | None]


def measured_state(
    t: float,
    pose: np.ndarray,
    theta: np.ndarray,
    theta_dot: np.ndarray,
    valid: bool,
    key: object = None,
) -> MeasuredState:
    """The MeasuredState of a state's numbers: valid only if flagged valid and all finite."""
    valid = bool(valid) and bool(
        np.all(np.isfinite(pose)) and np.all(np.isfinite(theta)) and np.all(np.isfinite(theta_dot))
    )
    return MeasuredState(t, pose, theta, theta_dot, valid, key)


@dataclass
class LivePrediction:
    """Feed `add_setpoint` from the setpoints and `add_state` from the measured states."""

    swimmer: Swimmer
    boundaries: CycleBoundaries = field(default_factory=CycleBoundaries)
    _cycle_model: PoseIntegrator | None = None
    _open_loop: PoseIntegrator | None = None
    _anchor: float = math.nan  # [s] the open-loop prediction's last anchoring
    _cycle_key: tuple[int, str] | None = None
    _cycle_ok: bool = False  # the cycle prediction holds (no too long gap since its anchor)
    _last_valid: MeasuredState | None = None
    _recent: deque[MeasuredState] = field(default_factory=lambda: deque(maxlen=cyc.SIDE))
    _intervals: deque[float] = field(default_factory=lambda: deque(maxlen=PERIOD_WINDOW))
    _last_t: float | None = None
    _pending: deque[MeasuredState] = field(default_factory=deque)
    _buffer: list[MeasuredState] = field(default_factory=list)  # processed, for the cycle summaries
    _next_summary: int = 0  # position in boundaries.cycles of the next cycle to summarise
    _setpoint_time: float = -math.inf

    def add_setpoint(
        self,
        stamp: float,
        phase: float,
        cycle: int,
        gait_id: str,
        state: int = 2,
        gait: object = None,
        frequency: float | None = None,
    ) -> list[Result]:
        """A setpoint arrived: its cycle boundary, and the states it lets through."""
        self.boundaries.add(stamp, phase, cycle, gait_id, state, gait, frequency)
        self._setpoint_time = max(self._setpoint_time, stamp)
        return self._drain(-math.inf)

    def add_state(self, sample: MeasuredState) -> list[Result]:
        """A measured state arrived: the results of every state that can now be processed."""
        self._pending.append(sample)
        return self._drain(-math.inf)

    def expire(self, now: float) -> list[Result]:
        """Process the states older than now - SETPOINT_WAIT [s] whatever they wait for (the
        end of a session: no later setpoint or sample will come)."""
        return self._drain(now - SETPOINT_WAIT)

    def flush(self) -> list[Result]:
        """Process every waiting state and summarise every finished cycle."""
        results = self._drain(math.inf)
        results += [(None, c) for c in self._summaries(final=True)]
        return results

    def refusal(self, n_angles: int, n_rates: int) -> str | None:
        """Why a state with these many joint angles and rates cannot be used; None if it can."""
        n = self.swimmer.n_joints
        if n_angles != n or n_rates != n:
            return f'state with {n_angles} joint angles, the robot has {n}: ignored'
        return None

    @property
    def waiting(self) -> tuple[float, float] | None:
        """(oldest, newest) stamp [s] of the states waiting for their setpoint; None if none."""
        return (self._pending[0].t, self._pending[-1].t) if self._pending else None

    @property
    def period(self) -> float:
        """Nominal sample period [s] so far (NaN before two samples)."""
        return float(np.median(self._intervals)) if self._intervals else math.nan

    def _drain(self, expired: float) -> list[Result]:
        results = []
        while self._pending and self._ready(expired):
            results.extend(self.update(self._pending.popleft()))
        return results

    def _ready(self, expired: float) -> bool:
        head = self._pending[0]
        newest = self._pending[-1].t
        waited = newest - head.t > SETPOINT_WAIT or head.t <= expired
        if not (head.t <= self._setpoint_time or waited):
            return False
        if self._after_gap(head):  # the bridge needs the valid samples after the gap
            after = sum(1 for s in self._pending if s.valid) - 1
            return after >= cyc.SIDE - 1 or waited
        return True

    def _after_gap(self, sample: MeasuredState) -> bool:
        last = self._last_valid
        return (
            sample.valid
            and last is not None
            and cyc.GAP_FACTOR * self.period < sample.t - last.t <= MAX_GAP
        )

    def update(self, sample: MeasuredState) -> list[Result]:
        """Process one sample: its prediction, and the summaries of the cycles it finished."""
        if self._last_t is not None and sample.t > self._last_t:
            self._intervals.append(sample.t - self._last_t)
        if self._last_t is not None and sample.t <= self._last_t:
            return [(self._held(sample), None)]  # a repeated (or older) stamp: no interval
        self._last_t = sample.t
        self._buffer.append(sample)
        position = self.boundaries.at(sample.t)
        info = self.boundaries.cycles[position] if position is not None else None
        if sample.valid:
            self._advance(sample, info)
        prediction = self._held(sample, info)
        return [(prediction, None)] + [(None, c) for c in self._summaries()]

    def _advance(self, sample: MeasuredState, info: CycleInfo | None) -> None:
        """Integrate both predictions to this valid sample; re-anchor where they must."""
        last = self._last_valid
        key = info.key if info is not None else None
        if self._open_loop is None:
            self._open_loop = PoseIntegrator(self.swimmer, sample.pose)
            self._cycle_model = PoseIntegrator(self.swimmer, sample.pose)
            self._anchor = sample.t
            self._cycle_ok = True
        elif sample.t - last.t > MAX_GAP:
            self._open_loop.reset(sample.pose, keep_sample=False)
            self._anchor = sample.t
            self._cycle_ok = False
        elif self._after_gap(sample):
            step = self._bridge(last, sample)
            for model in (self._open_loop, self._cycle_model):
                model.reset(se2.compose(model.pose, step), keep_sample=False)
        if key != self._cycle_key:  # the first valid sample of a cycle: re-anchor
            self._cycle_key = key
            self._cycle_model.reset(sample.pose, keep_sample=False)
            self._cycle_ok = True
        for model in (self._open_loop, self._cycle_model):
            model.step(sample.t, sample.theta, sample.theta_dot)
        self._last_valid = sample
        self._recent.append(sample)

    def _bridge(self, last: MeasuredState, sample: MeasuredState) -> np.ndarray:
        """The body-frame displacement from last to sample along the cubic through the valid
        samples on both sides of the gap (those after it still pending)."""
        after = [s for s in self._pending if s.valid][: cyc.SIDE - 1]
        around = [*self._recent, sample, *after]
        run = cyc.MeasuredRun(
            np.array([s.t for s in around]),
            np.array([s.pose for s in around]),
            np.array([s.theta for s in around]),
            np.array([s.theta_dot for s in around]),
            np.ones(len(around), dtype=bool),
        )
        valid = np.arange(len(around))
        pieces = cyc.bridge(run, valid, len(self._recent) - 1, last.t, sample.t, self.period)
        t0, t1, theta0, theta1, rate0, rate1 = pieces
        steps = interval_increments(self.swimmer, t1 - t0, theta0, theta1, rate0, rate1)
        total = np.zeros(3)
        for step in steps:
            total = se2.compose(total, step)
        return total

    def _held(self, sample: MeasuredState, info: CycleInfo | None = None) -> Prediction:
        started = self._open_loop is not None
        ok = started and self._cycle_ok and sample.valid
        return Prediction(
            sample.t,
            info.index if info is not None else -1,
            sample.pose.copy(),
            self._cycle_model.pose if started and self._cycle_ok else NAN_POSE.copy(),
            self._open_loop.pose if started else NAN_POSE.copy(),
            sample.valid,
            ok,
            self._anchor,
            sample.key,
        )

    def _summaries(self, final: bool = False) -> list[CycleResult]:
        """Summaries of the finished cycles whose samples after the end have arrived."""
        out = []
        while self._next_summary + 1 < len(self.boundaries.cycles):
            i = self._next_summary
            end = self.boundaries.times[i + 1]
            after = 0
            for s in reversed(self._buffer):
                if s.t < end or after >= cyc.SIDE:
                    break
                after += s.valid
            if not (final or after >= cyc.SIDE):
                break
            self._next_summary += 1
            info = self.boundaries.cycles[i]
            if not info.gait_id or not self._buffer or end <= self._buffer[0].t:
                continue  # the time before or between gaits, or before the first state
            out.append(self._summary(i, info))
            self._prune(end)
        return out

    def _summary(self, i: int, info: CycleInfo) -> CycleResult:
        buffer = self._buffer
        run = cyc.MeasuredRun(
            np.array([s.t for s in buffer]),
            np.array([s.pose for s in buffer]),
            np.array([s.theta for s in buffer]),
            np.array([s.theta_dot for s in buffer]),
            np.array([s.valid for s in buffer], dtype=bool),
        )
        cycle = cyc.cycle_of(run, np.flatnonzero(run.valid), i, self.boundaries, self.period)
        predicted = NAN_POSE.copy()
        if cycle.path is not None:
            predicted = cyc.predicted_nets(self.swimmer, [cycle.path])[0]
        return CycleResult(cycle, info, predicted)

    def _prune(self, start: float) -> None:
        """Forget samples not needed for cycles from start [s] on (keep SIDE valid before)."""
        kept = [k for k, s in enumerate(self._buffer) if s.valid and s.t <= start]
        if len(kept) > cyc.SIDE:
            del self._buffer[: kept[-cyc.SIDE]]


def processing_summary(times: Sequence[float]) -> str:
    """The shutdown report's line of processing times [s] (at least one): count, p50, p99."""
    ms = np.asarray(times) * 1e3
    return (
        f'{ms.size} states, processing p50 {np.percentile(ms, 50):.3f} ms, '
        f'p99 {np.percentile(ms, 99):.3f} ms'
    )


def stop(
    core: LivePrediction,
    take: Callable[[], object],
    sources_up: Callable[[], bool],
    clock: Callable[[], float],
    sleep: Callable[[float], None],
    wait: float = SOURCE_WAIT,
    poll: float = SOURCE_POLL,
) -> list[Result]:
    """The results left at the stop. `take` hands what has arrived to the core (a node: what
    DDS holds); then, while the states known at the stop wait for their setpoints and
    `sources_up()` (a setpoint publisher is there: a session stops the gait generator with
    the model, it sends a few more), what comes for up to `wait` [s] on `clock`; then every
    state is flushed. Flushed at once, those states would take the last known cycle where a
    replay of the recording, with the gait's last setpoints, gives the next."""
    take()
    stopped = core.waiting
    deadline = clock() + wait
    while stopped is not None:
        waiting = core.waiting
        done = waiting is None or waiting[0] > stopped[1] or not sources_up() or clock() > deadline
        take()  # after the look: what came before the publisher left
        if done:
            break
        sleep(poll)
    return core.flush()
