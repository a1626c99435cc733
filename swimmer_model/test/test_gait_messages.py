"""swimmer_msgs/Gait and the GaitSpec the setpoints carry, both ways (no DDS)."""

import numpy as np
from swimmer_msgs.msg import Gait

from swimmer_model.gait_generator.command import modulation_tag
from swimmer_model.gaits.values import GaitSpec, GaitState, Modulation, Setpoint
from swimmer_model.ros.gait_messages import (
    SetpointMessages,
    gait_msg,
    modulation_from_msg,
    modulation_msg,
    spec_from_msg,
)
from swimmer_model.ros.stamps import stamp_ns
from swimmer_model.trust.command_key import CommandSigner, create_key, load_key


def test_a_gait_message_is_the_spec_it_was_made_of():
    for spec in (
        GaitSpec('harmonic_3link', 0.78, 0.5, 1.2, 0.1, ramp_cycles=2, cycles=3),
        GaitSpec('harmonic', frequency=0.4, amplitudes=(0.3, 0.2), phases=(0.0, 1.0)),
        GaitSpec('harmonic', amplitudes=(0.3, 0.2), phases=(0.0, 1.0), offsets=(0.1, -0.1)),
    ):
        assert spec_from_msg(gait_msg(spec)) == spec


def test_a_family_this_side_does_not_know_is_none():
    assert spec_from_msg(Gait(family=7, amplitude=0.3)) is None


def test_signed_setpoints_and_modulations_verify_on_their_fields_and_untagged_without_a_key(
    tmp_path,
):
    signer = CommandSigner(load_key(create_key(tmp_path / 'command.key')))
    point = Setpoint(
        np.array([0.3, -0.2]), np.array([0.1, 0.0]), 1.5, 4, GaitState.RUNNING, 'run/h-1'
    )
    stamp = 1_700_000_000_123_456_789
    msg = SetpointMessages(['joint_1', 'joint_2'], signer).msg(point, stamp)
    fields = (msg.name, [0.3, -0.2], [0.1, 0.0], 'run/h-1', 4, 2)
    assert stamp_ns(msg.header.stamp) == stamp
    assert bytes(msg.tag) == signer.setpoint_tag(stamp, *fields)
    assert bytes(msg.tag) != signer.setpoint_tag(stamp + 1, *fields)
    assert len(SetpointMessages(['joint_1', 'joint_2']).msg(point, stamp).tag) == 0
    modulation = Modulation('run/h-1', 3, 0.7, 1.2, 0.1)
    signed = modulation_msg(modulation, stamp, signer)
    assert bytes(signed.tag) == modulation_tag(signer, modulation, stamp)
    assert bytes(signed.tag) == modulation_tag(signer, modulation_from_msg(signed), stamp)
    assert len(modulation_msg(modulation, stamp).tag) == 0
