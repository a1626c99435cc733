"""The fields a run keeps of each recorded message (decoded by the recording's own schemas).

One row per message of the four topics a run is read from: the mocap states, the gait
generator's setpoints, the model node's cycle summaries and the steering node's decisions.
"""

from __future__ import annotations

import math

from swimmer_model.ros import names

STATE_TOPIC = names.STATE  # relative: found under the robot's namespace in the file
SETPOINT_TOPIC = names.JOINT_SETPOINTS
CYCLES_TOPIC = names.CYCLES
STEERING_TOPIC = names.STEERING  # the steering node's decisions, when it ran
TOPICS = (STATE_TOPIC, SETPOINT_TOPIC, CYCLES_TOPIC, STEERING_TOPIC)
FAMILY_NAMES = ('harmonic_3link', 'travelling_wave', 'harmonic')  # swimmer_msgs/Gait FAMILY_


def stamp(header) -> float:
    """A message header's stamp [s]."""
    return header.stamp.sec + header.stamp.nanosec * 1e-9


def row(topic: str, msg, n: int):
    """The fields the run uses of one decoded message of `topic` (a state: a tuple, None
    when it has not `n` joint angles and rates; else a dict)."""
    if topic == STATE_TOPIC:
        if len(msg.joint_angles) != n or len(msg.joint_rates) != n:
            return None
        pose = msg.body_pose
        finite = all(map(math.isfinite, (pose.x, pose.y, pose.theta, *msg.joint_angles)))
        return (
            stamp(msg.header),
            (pose.x, pose.y, pose.theta),
            tuple(msg.joint_angles),
            tuple(msg.joint_rates),
            bool(msg.valid) and finite and all(map(math.isfinite, msg.joint_rates)),
            list(msg.joint_names),
        )
    if topic == STEERING_TOPIC:
        return {
            't': stamp(msg.header),
            'cycle': msg.cycle,
            'mode': msg.mode,
            'goal': msg.goal,
            'target': tuple(msg.target),
            'pose': (msg.pose.x, msg.pose.y, msg.pose.theta),
            'held': bool(msg.held),
            'offset': msg.offset,
            'stop': bool(msg.stop),
        }
    if topic == SETPOINT_TOPIC:
        gait = getattr(msg, 'gait', None)  # recordings from before the field have none
        return {
            't': stamp(msg.header),
            'phase': msg.phase,
            'cycle': msg.cycle,
            'gait_id': msg.gait_id,
            'state': msg.state,
            'gait': gait_dict(gait) if gait is not None and msg.gait_id else None,
            'position': tuple(msg.position),
        }
    return {
        'cycle': msg.cycle,
        'gait_id': msg.gait_id,
        'delta': msg.delta,
        'measured': (msg.measured_dx, msg.measured_dy, msg.measured_dyaw),
        'predicted': (msg.predicted_dx, msg.predicted_dy, msg.predicted_dyaw),
        'usable': getattr(msg, 'usable', None),
        'excluded': getattr(msg, 'excluded', None),
    }


def gait_dict(gait) -> dict:
    """A swimmer_msgs/Gait as summary.json's run.gait: the family by name, units in the keys."""
    family = FAMILY_NAMES[gait.family] if gait.family < len(FAMILY_NAMES) else str(gait.family)
    out = {
        'family': family,
        'amplitude_rad': gait.amplitude,
        'phase_rad': gait.phase,
        'offset_rad': gait.offset,
        'frequency_hz': gait.frequency,
        'ramp_cycles': gait.ramp_cycles,
        'cycles': gait.cycles,
    }
    if family == 'harmonic':
        out |= {
            'amplitudes_rad': list(gait.amplitudes),
            'phases_rad': list(gait.phases),
            'offsets_rad': list(gait.offsets),
        }
    return out
