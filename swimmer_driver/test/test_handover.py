"""The handover: items put on one thread reach the sink on the handover's own thread, in
order; put never waits for the sink; stop hands over what was put first; a sink failure is
reported and the next items still go."""

import threading

from swimmer_driver.servo.handover import Handover


def test_items_reach_the_sink_in_order_on_its_own_thread_and_put_never_waits():
    release, got = threading.Event(), []

    def slow_sink(item):
        release.wait()  # a publish blocked in DDS
        got.append((item, threading.current_thread().name))

    handover = Handover(slow_sink, name='echo')
    handover.start()
    for item in range(100):
        handover.put(item)  # returns at once although the sink is blocked
    assert got == []
    release.set()
    handover.stop(5.0)
    assert got == [(item, 'echo') for item in range(100)]
    handover.stop(5.0)  # stopping again is harmless


def test_a_sink_failure_is_reported_and_the_next_items_still_go():
    got, lines = [], []

    def sink(item):
        if item == 1:
            raise RuntimeError('context shutting down')
        got.append(item)

    handover = Handover(sink, name='echo', report=lines.append)
    handover.start()
    for item in range(3):
        handover.put(item)
    handover.stop(5.0)
    assert got == [0, 2]
    assert lines == ["echo: RuntimeError('context shutting down')"]
