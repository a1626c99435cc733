"""swimmer_msgs/Gait and the GaitSpec the setpoints carry, both ways (no DDS)."""

from swimmer_msgs.msg import Gait

from swimmer_model.gaits.values import GaitSpec
from swimmer_model.ros.gait_messages import gait_msg, spec_from_msg


def test_a_gait_message_is_the_spec_it_was_made_of():
    for spec in (
        GaitSpec('harmonic_3link', 0.78, 0.5, 1.2, 0.1, ramp_cycles=2, cycles=3),
        GaitSpec('harmonic', frequency=0.4, amplitudes=(0.3, 0.2), phases=(0.0, 1.0)),
        GaitSpec('harmonic', amplitudes=(0.3, 0.2), phases=(0.0, 1.0), offsets=(0.1, -0.1)),
    ):
        assert spec_from_msg(gait_msg(spec)) == spec


def test_a_family_this_side_does_not_know_is_none():
    assert spec_from_msg(Gait(family=7, amplitude=0.3)) is None
