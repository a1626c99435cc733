"""The servo driver's messages from its cores' values: the ServoFrame echo of a frame the
pump wrote, and the diagnostics array."""

from collections.abc import Mapping, Sequence

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from std_msgs.msg import Header
from swimmer_msgs.msg import ServoFrame

from swimmer_driver.servo.core import FrameCommand
from swimmer_driver.servo.driver_status import Level


def frame_message(
    stamp: Time, command: FrameCommand, joint_names: Sequence[str], sequence: int
) -> ServoFrame:
    """What a frame carried: armed state, the commanded angles [rad], the 16 channels, and
    its number among the frames written, stamped `stamp`."""
    return ServoFrame(
        header=Header(stamp=stamp),
        armed=command.armed,
        joint_names=list(joint_names),
        commanded=list(command.commanded_angles),
        channels=list(command.channels),
        sequence=sequence,
    )


def diagnostics_message(
    stamp: Time,
    name: str,
    level: Level,
    message: str,
    hardware_id: str,
    values: Mapping[str, object],
) -> DiagnosticArray:
    """A DiagnosticArray stamped `stamp` with one status, its values as strings."""
    status = DiagnosticStatus(
        level=bytes([level]),
        name=name,
        message=message,
        hardware_id=hardware_id,
        values=[KeyValue(key=k, value=str(v)) for k, v in values.items()],
    )
    return DiagnosticArray(header=Header(stamp=stamp), status=[status])
