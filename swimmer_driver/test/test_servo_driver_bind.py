"""servo_driver's bind service over DDS (the node under the namespace /swimmer): the node, as
a process, binds an unbound simulated receiver (in this process, on a real pty, reporting
MULTI telemetry or not) which then follows its frames; a bind while armed is refused."""

import subprocess
import sys
import time
from pathlib import Path

import pytest
from std_srvs.srv import SetBool, Trigger

from swimmer_driver.servo.calibration import load_calibration
from swimmer_driver.sim.transmitter import SimTransmitter

pytestmark = pytest.mark.ros

CALIBRATION_PATH = (
    Path(__file__).resolve().parents[2] / 'swimmer_bringup' / 'config' / 'servos_3link.yaml'
)
CALIBRATION = load_calibration(CALIBRATION_PATH)
TIMEOUT = 30.0  # [s] discovery, the bind window and the answer on a loaded machine


@pytest.mark.parametrize('telemetry', [True, False], ids=['telemetry', 'no telemetry'])
def test_bind_service_binds_an_unbound_receiver(telemetry, ros_probe, tmp_path):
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
            '-r',
            '__ns:=/swimmer',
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
    try:
        armed = ros_probe.call(SetBool, '/swimmer/arm', SetBool.Request(data=True), TIMEOUT)
        assert armed.success
        assert receiver.counters.frames == 0 and receiver.counters.ignored > 0  # unbound
        refused = ros_probe.call(Trigger, '/swimmer/bind', Trigger.Request(), TIMEOUT)
        assert not refused.success and 'disarm' in refused.message
        ros_probe.call(SetBool, '/swimmer/arm', SetBool.Request(data=False), TIMEOUT)
        response = ros_probe.call(Trigger, '/swimmer/bind', Trigger.Request(), TIMEOUT)
        assert receiver.rx_num == 5 and receiver.counters.binds == 1
        if telemetry:
            assert response.success and 'answered' in response.message, response.message
        else:  # bound, but the module cannot say so: the caller must look
            assert not response.success and 'test motion' in response.message
        followed = receiver.counters.frames
        time.sleep(0.3)
        assert receiver.counters.frames > followed + 10  # it follows the driver now
    finally:
        proc.terminate()
        proc.wait(timeout=TIMEOUT)
        log.close()
        transmitter.stop()
        print((tmp_path / 'driver.log').read_text())
