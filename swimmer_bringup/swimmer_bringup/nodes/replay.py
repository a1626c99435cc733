"""Replay node: republishes a recording's messages with their recorded timing, and /clock.

Messages go out as the recorded CDR bytes, in log-time order, each at its recorded offset
from the first divided by rate (recording.replay_timing), on the topics and with the QoS of
recording.replay_plan; /clock carries the recording time (for use_sim_time). Exits when done
unless loop is set; a killed recorder's file replays its complete chunks. foxglove:=true serves
the messages on Foxglove too, on the recording's time: `replay: serving ws://HOST:PORT`.
"""

import threading
from collections import Counter

from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from swimmer_bringup.recording.replay_parameters import ReplayParams
from swimmer_bringup.recording.replay_plan import CLOCK_TOPIC, PlanError, plan
from swimmer_bringup.recording.replay_timing import Playback
from swimmer_bringup.view.live_server import LiveServer, LiveServerError
from swimmer_model.recording.reader import Recording, RecordingError
from swimmer_model.ros.fast_exit import exit_now
from swimmer_model.ros.node_main import NodeStartError, run
from swimmer_model.ros.params import declare, param_specs
from swimmer_model.supervisor_lines import serving_line
from swimmer_model.units import NS_PER_S

DESCRIPTION = __doc__.split('\n\n')[0]
PARAMS = param_specs(ReplayParams)
ACK_TIMEOUT = 5.0  # s for subscribers to acknowledge the last messages before exiting
SUBSCRIBER_POLL = 0.05  # s between checks for subscribers


class Replay(Node):
    """Plays one recording on its own thread; the executor only ends the node when done."""

    def __init__(self) -> None:
        super().__init__('replay')
        self._params = p = declare(self, PARAMS)
        if not p['file']:
            raise NodeStartError('no recording given: set file:=PATH')
        try:
            self._recording = Recording(p['file'])
            self._plan = plan(self._recording, p, self.get_logger())
        except (RecordingError, PlanError) as error:
            raise NodeStartError(str(error)) from None
        self._outputs = {
            out.topic: self.create_publisher(
                out.msg_type,
                out.name,
                QoSProfile(
                    depth=p['qos_depth'],
                    reliability=ReliabilityPolicy[out.reliability.upper()],
                    durability=DurabilityPolicy[out.durability.upper()],
                ),
            )
            for out in self._plan.outputs
        }
        self._clock_out = (
            self.create_publisher(Clock, CLOCK_TOPIC, 10) if p['clock_frequency'] > 0 else None
        )
        self._live = self._serve() if p['foxglove'] else None
        self.published: Counter[str] = Counter()
        self._failure: str | None = None
        self._stop = threading.Event()
        self._done = self.create_guard_condition(self._end)
        self._thread = threading.Thread(target=self._play, name='replay', daemon=True)
        self._thread.start()

    def _serve(self) -> LiveServer:
        """The Foxglove server of the replayed topics, as they are published."""
        try:
            live = LiveServer(self._params['foxglove_port'], name='replay', playback=True)
        except LiveServerError as error:
            raise NodeStartError(str(error)) from None
        if live.note:
            self.get_logger().warning(live.note)
        for out in self._plan.outputs:
            live.advertise(out.name, out.type_name)
        print(serving_line(self.get_name(), live.url), flush=True)
        return live

    def _play(self) -> None:
        """The playing thread: play, then have the executor end the node."""
        p = self._params
        playback = Playback(p['rate'], p['clock_frequency'], p['loop'], self._stop)
        wanted = p['wait_for_subscribers']
        if wanted:
            self.get_logger().info(f'waiting for {wanted} subscriber(s) on every topic')

        def ready() -> bool:
            return all(out.get_subscription_count() >= wanted for out in self._outputs.values())

        try:
            if playback.start(ready, p['delay'], SUBSCRIBER_POLL):
                clock = self._publish_clock if self._clock_out else None
                summary = playback.play(
                    lambda: self._plan.messages(self._recording), self._publish, clock
                )
                print(f'{self.get_name()}: {summary}', flush=True)
                for publisher in self._outputs.values():
                    if not self._stop.is_set():
                        publisher.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT))
        except RecordingError as error:
            self._failure = str(error)
        self._done.trigger()

    def _publish(self, key: tuple[str, int], data: bytes) -> None:
        topic, log_time = key
        publisher = self._outputs[topic]
        publisher.publish(data)
        self.published[topic] += 1
        if self._live is not None:
            self._live.log(publisher.topic_name, data, log_time)

    def _publish_clock(self, recording_time: int) -> None:
        message = Clock()
        message.clock.sec, message.clock.nanosec = divmod(recording_time, NS_PER_S)
        self._clock_out.publish(message)
        if self._live is not None:
            self._live.broadcast_time(recording_time)

    def _end(self) -> None:
        """In the executor, once playing ended: exit, with the failure if there was one."""
        if self._failure is not None:
            raise NodeStartError(self._failure)  # run() reports it in one line, exit 1
        self.context.try_shutdown()

    def shutdown(self) -> None:
        """Stop playing; print what was published per topic."""
        self._stop.set()
        self._thread.join()
        if self._live is not None:
            self._live.stop()
        for topic, publisher in sorted(self._outputs.items()):
            print(
                f'{self.get_name()}: published {self.published[topic]} messages on '
                f'{publisher.topic_name}',
                flush=True,
            )


def main() -> None:
    exit_now(run(Replay, 'replay', DESCRIPTION, PARAMS))


if __name__ == '__main__':
    main()
