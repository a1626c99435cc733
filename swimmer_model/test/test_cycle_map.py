"""The steering controller's command from a gait: the gait's amplitude and phase, straight
and forward, whatever offset the gait has."""

from swimmer_model.control.cycle_map import SteeringCommand
from swimmer_model.gaits.values import GaitSpec


def test_a_steering_command_of_a_gait_starts_straight_and_forward():
    spec = GaitSpec('harmonic_3link', amplitude=0.78, frequency=0.5, phase=1.2, offset=0.1)
    command = SteeringCommand.of(spec, 2)
    assert command == SteeringCommand('harmonic_3link', 2, 0.78, 1.2, 0.0, 1)
    assert command.params() == GaitSpec('harmonic_3link', 0.78, phase=1.2).coefficients()
