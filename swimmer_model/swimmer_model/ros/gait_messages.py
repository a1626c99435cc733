"""swimmer_msgs gait messages <-> the gait cores' values, in one place.

Gait -> a gait mapping (as the session file's `gait:` section), the raw input a set_gait
request's gait is checked from; Gait <-> GaitSpec, a gait that was checked (the setpoints');
a schedule's Setpoint -> JointSetpoints; GaitModulation <-> Modulation. Stamps are integer
nanoseconds. With the session's command key (swimmer_model.trust) the JointSetpoints and
GaitModulation built here carry its tag over the fields they are checked on.
"""

from swimmer_msgs.msg import Gait, GaitModulation, JointSetpoints

from swimmer_model.config.gait import PER_JOINT
from swimmer_model.gait_generator.command import modulation_tag
from swimmer_model.gaits.families import GAIT_FAMILIES
from swimmer_model.gaits.values import GaitSpec, Modulation, Setpoint
from swimmer_model.ros.stamps import ns_stamp
from swimmer_model.trust.command_key import CommandSigner


def gait_from_msg(gait: Gait) -> dict:
    """A swimmer_msgs/Gait as a gait mapping (family by name; an unknown index stays a
    number, which the schema refuses; empty per-joint lists left out)."""
    data = {
        'family': GAIT_FAMILIES[gait.family] if gait.family < len(GAIT_FAMILIES) else gait.family,
        'amplitude': gait.amplitude,
        'frequency': gait.frequency,
        'phase': gait.phase,
        'offset': gait.offset,
        'ramp_cycles': gait.ramp_cycles,
        'cycles': gait.cycles,
    }
    for key in PER_JOINT:
        if len(getattr(gait, key)):
            data[key] = [float(v) for v in getattr(gait, key)]
    return data


def spec_from_msg(gait: Gait) -> GaitSpec | None:
    """The GaitSpec a swimmer_msgs/Gait of the setpoints carries (None: a family index this
    side does not know)."""
    if gait.family >= len(GAIT_FAMILIES):
        return None
    return GaitSpec(
        GAIT_FAMILIES[gait.family],
        float(gait.amplitude),
        float(gait.frequency),
        float(gait.phase),
        float(gait.offset),
        tuple(float(v) for v in gait.amplitudes),
        tuple(float(v) for v in gait.phases),
        tuple(float(v) for v in gait.offsets),
        int(gait.ramp_cycles),
        int(gait.cycles),
    )


def gait_msg(spec: GaitSpec | None) -> Gait:
    """The swimmer_msgs/Gait of a GaitSpec (an all-zero one for None: idle)."""
    if spec is None:
        return Gait()
    return Gait(
        family=GAIT_FAMILIES.index(spec.family),
        amplitude=float(spec.amplitude),
        frequency=float(spec.frequency),
        phase=float(spec.phase),
        offset=float(spec.offset),
        amplitudes=[float(v) for v in spec.amplitudes],
        phases=[float(v) for v in spec.phases],
        offsets=[float(v) for v in spec.offsets],
        ramp_cycles=int(spec.ramp_cycles),
        cycles=int(spec.cycles),
    )


class SetpointMessages:
    """JointSetpoints of a schedule's setpoints for the joints named, signed by `signer`
    (None: untagged); the Gait message built once per gait (and frequency)."""

    def __init__(self, joint_names: list[str], signer: CommandSigner | None = None) -> None:
        self.joint_names = list(joint_names)
        self.signer = signer
        self._gait: tuple[GaitSpec | None, Gait] | None = None

    def msg(self, point: Setpoint, stamp_ns: int) -> JointSetpoints:
        msg = JointSetpoints(
            name=self.joint_names,
            position=point.position.tolist(),
            velocity=point.velocity.tolist(),
            phase=point.phase,
            cycle=point.cycle,
            gait_id=point.gait_id,
            state=int(point.state),
            gait=self.gait_of(point.spec),
        )
        msg.header.stamp = ns_stamp(stamp_ns)
        if self.signer is not None:
            fields = (msg.name, msg.position, msg.velocity, msg.gait_id, msg.cycle, msg.state)
            msg.tag = list(self.signer.setpoint_tag(stamp_ns, *fields))
        return msg

    def gait_of(self, spec: GaitSpec | None) -> Gait:
        if self._gait is None or self._gait[0] != spec:
            self._gait = (spec, gait_msg(spec))
        return self._gait[1]


def modulation_from_msg(msg: GaitModulation) -> Modulation:
    return Modulation(
        msg.gait_id, int(msg.cycle), msg.amplitude, msg.phase, msg.offset, bool(msg.stop)
    )


def modulation_msg(
    modulation: Modulation, stamp_ns: int, signer: CommandSigner | None = None
) -> GaitModulation:
    """The GaitModulation of `modulation` stamped `stamp_ns`, tagged by `signer` if given."""
    msg = GaitModulation(
        gait_id=modulation.gait_id,
        cycle=modulation.cycle,
        amplitude=float(modulation.amplitude),
        phase=float(modulation.phase),
        offset=float(modulation.offset),
        stop=modulation.stop,
    )
    msg.header.stamp = ns_stamp(stamp_ns)
    if signer is not None:
        msg.tag = list(modulation_tag(signer, modulation_from_msg(msg), stamp_ns))
    return msg
