"""The servo driver's messages from its cores' values: the ServoFrame echo of a frame the
pump wrote, and the diagnostics status."""

from collections.abc import Mapping, Sequence

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from swimmer_msgs.msg import ServoFrame

from swimmer_driver.servo.core import FrameCommand
from swimmer_driver.servo.driver_status import Level


def frame_message(command: FrameCommand, joint_names: Sequence[str], sequence: int) -> ServoFrame:
    """What a frame carried: armed state, the commanded angles [rad], the 16 channels, and
    its number among the frames written (the header's stamp is the caller's)."""
    return ServoFrame(
        armed=command.armed,
        joint_names=list(joint_names),
        commanded=list(command.commanded_angles),
        channels=list(command.channels),
        sequence=sequence,
    )


def status_message(
    name: str, level: Level, message: str, hardware_id: str, values: Mapping[str, object]
) -> DiagnosticStatus:
    """A DiagnosticStatus with the values as strings."""
    return DiagnosticStatus(
        level=bytes([level]),
        name=name,
        message=message,
        hardware_id=hardware_id,
        values=[KeyValue(key=k, value=str(v)) for k, v in values.items()],
    )
