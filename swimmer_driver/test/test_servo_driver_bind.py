"""servo_driver's /swimmer/bind over DDS: the node, as a process, binds an unbound simulated
receiver (in this process, on a real pty, reporting MULTI telemetry) which then follows its
frames; a bind while armed is refused."""

import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_srvs.srv import SetBool, Trigger

from swimmer_driver.servo.calibration import load_calibration
from swimmer_driver.sim.transmitter import SimTransmitter

pytestmark = pytest.mark.ros

CALIBRATION_PATH = (
    Path(__file__).resolve().parents[2] / 'swimmer_bringup' / 'config' / 'servos_3link.yaml'
)
CALIBRATION = load_calibration(CALIBRATION_PATH)
TIMEOUT = 30.0  # [s] discovery, the bind window and the answer on a loaded machine


def call(node: Node, client, request):
    assert client.wait_for_service(timeout_sec=TIMEOUT)
    future = client.call_async(request)
    deadline = time.monotonic() + TIMEOUT
    while not future.done():
        assert time.monotonic() < deadline, 'no service response'
        time.sleep(0.02)
    return future.result()


@pytest.mark.parametrize('telemetry', [True, False], ids=['telemetry', 'no telemetry'])
def test_bind_service_binds_an_unbound_receiver(telemetry, tmp_path):
    if not os.environ.get('ROS_DOMAIN_ID'):
        pytest.exit('run the tests through ros_ws/swimmer test (ROS isolation not set)', 2)
    transmitter = SimTransmitter(CALIBRATION, rx_num=None, telemetry=telemetry)
    port = transmitter.start()
    receiver = transmitter.receiver
    log = open(tmp_path / 'driver.log', 'w')  # noqa: SIM115 closed below
    proc = subprocess.Popen(
        [
            sys.executable,
            '-m',
            'swimmer_driver.nodes.servo_driver',
            '--ros-args',
            '-p',
            f'calibration:={CALIBRATION_PATH}',
            '-p',
            f'port:={port}',
            '-p',
            'rx_num:=5',
        ],
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    context = rclpy.Context()
    rclpy.init(context=context)
    node = Node('bind_probe', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    threading.Thread(target=executor.spin, daemon=True).start()
    try:
        bind = node.create_client(Trigger, '/swimmer/bind')
        arm = node.create_client(SetBool, '/swimmer/arm')
        assert bind.wait_for_service(timeout_sec=TIMEOUT)
        time.sleep(0.3)
        assert receiver.counters.frames == 0 and receiver.counters.ignored > 10  # unbound
        assert call(node, arm, SetBool.Request(data=True)).success
        refused = call(node, bind, Trigger.Request())
        assert not refused.success and 'disarm' in refused.message
        assert call(node, arm, SetBool.Request(data=False)).success
        response = call(node, bind, Trigger.Request())
        assert receiver.rx_num == 5 and receiver.counters.binds == 1
        if telemetry:
            assert response.success and 'answered' in response.message, response.message
        else:  # bound, but the module cannot say so: the caller must look
            assert not response.success and 'test motion' in response.message
        followed = receiver.counters.frames
        time.sleep(0.3)
        assert receiver.counters.frames > followed + 10  # it follows the driver now
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
        proc.terminate()
        proc.wait(timeout=TIMEOUT)
        log.close()
        transmitter.stop()
        print((tmp_path / 'driver.log').read_text())
