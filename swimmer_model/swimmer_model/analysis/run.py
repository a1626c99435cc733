"""A session's recording read into one value, the Run, that the report and the sweep analyse.

read_recording decodes a recording (single file, split or recovered) with the file's own
schemas: the mocap states sorted by stamp, the recorded session's setpoints as commands and
cycle boundaries, the model node's cycle summaries and the steering node's decisions, the
robot geometry and the metadata. Needs no ROS.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from swimmer_model.analysis.cycle_boundaries import CycleBoundaries
from swimmer_model.analysis.cycles import MeasuredRun
from swimmer_model.analysis.run_messages import (
    CYCLES_TOPIC,
    SETPOINT_TOPIC,
    STATE_TOPIC,
    STEERING_TOPIC,
    TOPICS,
    row,
)
from swimmer_model.config.pool_geometry import LAB_POOL, PoolGeometry
from swimmer_model.config.robot import load_robot, robot_from_text
from swimmer_model.config.schema import ConfigError
from swimmer_model.physics.geometry import Swimmer
from swimmer_model.recording.reader import Recording, RecordingError, decoded_messages
from swimmer_model.recording.swimmer_cdr import fast_decoder
from swimmer_model.ros import names


class ReportError(RuntimeError):
    """The recording cannot be analysed; the message says why."""


@dataclass(frozen=True)
class Commands:
    """The gait generator's setpoints: times [s] and joint angles [rad]."""

    t: np.ndarray
    position: np.ndarray


@dataclass(frozen=True)
class Run:
    """What the analysis needs from one recording."""

    states: MeasuredRun
    boundaries: CycleBoundaries
    swimmer: Swimmer
    commands: Commands
    node_cycles: list[dict]  # the model node's own CycleSummary messages, if recorded
    metadata: dict[str, dict[str, str]]
    path: Path
    joint_names: list[str] = field(default_factory=list)
    steering: list[dict] = field(default_factory=list)  # one per cycle boundary, if steered

    @property
    def origin(self) -> float:
        """The session start [s]: the first state or setpoint stamp."""
        first = [self.states.t[0]] + ([self.commands.t[0]] if self.commands.t.size else [])
        return float(min(first))

    def document(self, name: str):
        """The recorded configuration `name` ('robot', 'session', 'mocap') parsed, else None."""
        text = self.metadata.get(name, {}).get('yaml')
        return yaml.safe_load(text) if text else None

    def joint_name(self, j: int) -> str:
        """The recorded name of joint j (0-based), else joint_<j + 1>."""
        return self.joint_names[j] if j < len(self.joint_names) else f'joint_{j + 1}'


def robot_namespace(topics: set[str], metadata: dict[str, dict[str, str]]) -> str:
    """The namespace of the recorded robot: the run's, else the one namespace whose state
    topic is in the file ('/' for a robot recorded without one)."""
    namespace = metadata.get('run', {}).get('namespace')
    if namespace:
        return namespace
    found = sorted(t[: -len(STATE_TOPIC)] or '/' for t in topics if t.endswith('/' + STATE_TOPIC))
    if len(found) > 1:
        raise ReportError(f'several robots recorded ({", ".join(found)}); no run metadata')
    return found[0] if found else '/'


def session_setpoints(setpoints: list[dict], run_id: str) -> list[dict]:
    """The setpoints of the recorded session only: its gait ids ('<run_id>/...') and its idle
    (neutral, no gait id) ones; an outsider's, which its driver refused, are left out."""
    if not run_id:
        return setpoints
    return [
        s
        for s in setpoints
        if s['gait_id'].startswith(f'{run_id}/') or (not s['gait_id'] and not any(s['position']))
    ]


def read_recording(path: Path, robot: Path | None = None) -> Run:
    """The Run of a recording: states, setpoints and cycle summaries (single file, split or
    recovered), decoded from the file's own schemas; `robot` replaces the recorded geometry."""
    columns: dict[str, list] = {topic: [] for topic in TOPICS}
    try:
        recording = Recording(path)
        metadata = recording.metadata
        swimmer = recorded_swimmer(metadata, robot, path)
        n = swimmer.n_joints
        namespace = robot_namespace(set(recording.topics), metadata)
        full = {names.resolve(topic, namespace): topic for topic in columns}
        topics = set(recording.topics) & set(full)
        # Any order: states and setpoints are sorted by their stamps below.
        messages = decoded_messages(recording, topics, fast=fast_decoder, in_order=False)
        for _, channel, _, msg in messages:
            topic = full[channel.topic]
            columns[topic].append(row(topic, msg, n))
    except RecordingError as error:
        raise ReportError(f'cannot read the recording: {error}') from None
    states = [s for s in columns[STATE_TOPIC] if s is not None]
    if not states:
        raise ReportError(f'{path}: no {STATE_TOPIC} messages with {n} joint angles')
    states.sort(key=lambda s: s[0])
    t = np.array([s[0] for s in states])
    # The model integrates between samples: a repeated stamp carries no new interval.
    keep = np.flatnonzero(np.r_[True, np.diff(t) > 0])
    states = [states[i] for i in keep]
    measured = MeasuredRun(
        t=t[keep],
        pose=np.array([s[1] for s in states]),
        theta=np.array([s[2] for s in states]),
        theta_dot=np.array([s[3] for s in states]),
        valid=np.array([s[4] for s in states], dtype=bool),
    )
    run_id = metadata.get('run', {}).get('run_id', '')
    setpoints = sorted(session_setpoints(columns[SETPOINT_TOPIC], run_id), key=lambda s: s['t'])
    boundaries = CycleBoundaries()
    for s in setpoints:
        frequency = s['gait']['frequency_hz'] if s['gait'] else None
        boundaries.add(
            s['t'], s['phase'], s['cycle'], s['gait_id'], s['state'], s['gait'], frequency
        )
    commands = [s for s in setpoints if len(s['position']) == n]
    return Run(
        measured,
        boundaries,
        swimmer,
        Commands(
            np.array([s['t'] for s in commands]),
            np.array([s['position'] for s in commands]).reshape(-1, n),
        ),
        columns[CYCLES_TOPIC],
        metadata,
        Path(path),
        states[0][5],
        sorted(columns[STEERING_TOPIC], key=lambda d: d['t']),
    )


def recorded_swimmer(
    metadata: dict[str, dict[str, str]], robot: Path | None, path: Path
) -> Swimmer:
    """The robot geometry: from the `robot` file, else from the recording's 'robot' metadata."""
    try:
        if robot is not None:
            return load_robot(robot).swimmer
        text = metadata.get('robot', {}).get('yaml')
        if text is not None:
            return robot_from_text(text, f"{path}: metadata 'robot'").swimmer
    except ConfigError as error:
        raise ReportError(f'robot configuration: {error}') from None
    raise ReportError(f'{path}: no robot configuration in the metadata; pass --robot')


def pool_of(run: Run) -> PoolGeometry:
    """The pool the run's mocap frame describes (the recorded mocap configuration's
    mocap.pool), else the paper's pool."""
    document = run.document('mocap')
    section = document.get('mocap') if isinstance(document, dict) else None
    pool = section.get('pool') if isinstance(section, dict) else None
    try:
        return PoolGeometry.model_validate(pool) if isinstance(pool, dict) else LAB_POOL
    except ValueError:
        return LAB_POOL
