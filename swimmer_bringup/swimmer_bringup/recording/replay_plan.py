"""What a replay plays: the recorded topics chosen, the names and QoS they go out with, and
where in the recording it starts.

All recorded topics unless some are asked for (each must be in the recording); the recorded
/clock not, when the replay publishes its own; each published under its remapped name
(FROM:=TO) with a QoS adapted to the recorded publishers (rosbag2's rule, as recorded).

Pure: the node makes a publisher per Output.
"""

from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass

from swimmer_model.control.log import Log
from swimmer_model.recording.message_schemas import DefinitionNotFound, adapted_qos, message_class
from swimmer_model.recording.reader import Recording
from swimmer_model.units import NS_PER_S

CLOCK_TOPIC = '/clock'


class PlanError(ValueError):
    """The replay cannot play as asked: the one-line reason."""


@dataclass(frozen=True)
class Output:
    """One replayed topic."""

    topic: str  # as recorded
    name: str  # as published (remapped)
    type_name: str
    msg_type: type
    reliability: str
    durability: str


@dataclass(frozen=True)
class Plan:
    """The outputs and the log time to start at [ns]."""

    outputs: list[Output]
    start_time: int

    def messages(self, recording: Recording) -> Iterator[tuple[tuple[str, int], int, bytes]]:
        """The Player's items: ((topic, log_time), log_time, data) in log-time order."""
        topics = [output.topic for output in self.outputs]
        for _, channel, message in recording.messages(topics, self.start_time):
            yield (channel.topic, message.log_time), message.log_time, message.data


def remapping(items: Sequence[str]) -> dict[str, str]:
    """FROM:=TO items ('' ignored) as a dict."""
    remap = {}
    for item in filter(None, items):
        source, separator, target = item.partition(':=')
        if not (separator and source and target):
            raise PlanError(f'remap: {item!r} is not FROM:=TO')
        remap[source] = target
    return remap


def plan(
    recording: Recording,
    p: Mapping,
    log: Log,
    resolve: Callable[[str], type] = message_class,
) -> Plan:
    """The plan of a replay of recording with the replay's parameters p (file, topics,
    remap, start_offset, clock_frequency); PlanError if it cannot play as asked. What the
    user should know goes to log."""
    name, own_clock = p['file'], p['clock_frequency'] > 0
    first = recording.start_time()
    if first is None:
        raise PlanError(f'{name}: no messages')
    recorded = recording.topics
    if not recording.complete:
        log.warning(
            f'{name}: no summary (the recorder was killed?): replaying its complete chunks',
        )
    asked = [topic for topic in p['topics'] if topic]
    missing = [topic for topic in asked if topic not in recorded]
    if missing:
        raise PlanError(f'not in the recording: {", ".join(missing)}')
    chosen = asked or sorted(recorded)
    if own_clock and CLOCK_TOPIC in chosen:
        log.info('not replaying the recorded /clock: publishing our own')
        chosen.remove(CLOCK_TOPIC)
    if not chosen:
        raise PlanError('no topics to replay')
    names = remapping(p['remap'])
    classes, unknown = {}, []
    for topic in chosen:
        try:
            classes[topic] = resolve(recorded[topic].type_name)
        except (ImportError, AttributeError, DefinitionNotFound):
            unknown.append(f'{topic} [{recorded[topic].type_name or "no type"}]')
    if unknown:
        raise PlanError(
            f'message types not installed: {", ".join(unknown)} (leave them out with topics:=[...])'
        )
    outputs = [
        Output(
            topic,
            names.get(topic, topic),
            recorded[topic].type_name,
            classes[topic],
            *adapted_qos(recorded[topic].offered_qos),
        )
        for topic in chosen
    ]
    return Plan(outputs, first + round(p['start_offset'] * NS_PER_S))
