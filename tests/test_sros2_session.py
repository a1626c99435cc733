"""SROS2, where the ROS installation has it: with a keystore, an enclave per node and the
Enforce strategy, a participant that is not enrolled cannot publish setpoints the servo
driver takes (its command key is off here, so only DDS security keeps the outsider out),
while an enrolled one can.

Skipped where `sros2` is not importable (the PyPI wheels have no `ros2 security`).
"""

import importlib.util
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = [
    pytest.mark.ros,
    pytest.mark.skipif(
        importlib.util.find_spec('sros2') is None,
        reason='sros2 is not importable: no `ros2 security` in this ROS installation',
    ),
]

CONFIG = Path(__file__).resolve().parents[1] / 'swimmer_bringup' / 'config'
CALIBRATION = CONFIG / 'servos_3link.yaml'
DRIVER, PUBLISHER, READER = '/swimmer/servo_driver', '/swimmer/gait_generator', '/swimmer/reader'
PEER = """
import sys, time, rclpy
from swimmer_msgs.msg import JointSetpoints, ServoFrame
rclpy.init(args=['peer', '--ros-args', '--enclave', sys.argv[4]] if len(sys.argv) > 4 else None)
node = rclpy.create_node(sys.argv[1], namespace='/swimmer')
if sys.argv[2] == 'read':
    seen = []
    node.create_subscription(ServoFrame, 'servo_frames', lambda m: seen.append(m), 10)
    end = time.monotonic() + float(sys.argv[3])
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.1)
    print(max((max(map(abs, m.commanded)) for m in seen), default=-1.0))
else:
    pub = node.create_publisher(JointSetpoints, 'joint_setpoints', 10)
    end = time.monotonic() + float(sys.argv[3])
    while time.monotonic() < end:
        msg = JointSetpoints(name=['joint_1', 'joint_2'], position=[float(sys.argv[2])] * 2)
        msg.header.stamp = node.get_clock().now().to_msg()
        pub.publish(msg)
        time.sleep(0.02)
"""


def secure_env(keystore: Path, secured: bool) -> dict[str, str]:
    """The environment of a participant: with the keystore enforced, or not secured."""
    env = {k: v for k, v in os.environ.items() if not k.startswith('ROS_SECURITY_')}
    if secured:
        env |= {
            'ROS_SECURITY_KEYSTORE': str(keystore),
            'ROS_SECURITY_ENABLE': 'true',
            'ROS_SECURITY_STRATEGY': 'Enforce',
        }
    return env


def peer(keystore: Path, enclave: str | None, *args: str) -> subprocess.Popen:
    """A reader or publisher in `enclave` (--ros-args --enclave), or not enrolled (None)."""
    return subprocess.Popen(
        [sys.executable, '-c', PEER, *args, *([enclave] if enclave else [])],
        env=secure_env(keystore, enclave is not None),
        stdout=subprocess.PIPE,
        text=True,
    )


def largest_commanded(keystore: Path, publisher: str | None, pose: float) -> float:
    """The largest commanded angle [rad] an enrolled reader sees on servo_frames while
    `publisher`'s enclave (None: not enrolled) publishes `pose` for 4 s."""
    reader = peer(keystore, READER, 'reader', 'read', '6')
    time.sleep(1.0)
    peer(keystore, publisher, 'gait_generator', str(pose), '4').wait(timeout=30)
    out, _ = reader.communicate(timeout=30)
    return float(out.strip())


def test_a_participant_not_enrolled_cannot_move_the_servos(tmp_path):
    keystore = tmp_path / 'keystore'
    subprocess.run(['ros2', 'security', 'create_keystore', str(keystore)], check=True)
    for enclave in (DRIVER, PUBLISHER, READER):
        subprocess.run(['ros2', 'security', 'create_enclave', str(keystore), enclave], check=True)
    driver = subprocess.Popen(
        [sys.executable, '-m', 'swimmer_driver.nodes.servo_driver', '--ros-args']
        + ['-r', '__ns:=/swimmer', '--enclave', DRIVER, '-p', f'calibration:={CALIBRATION}']
        + ['-p', 'port:=loop://', '-p', 'arm_on_start:=true'],
        env=secure_env(keystore, True),
    )
    try:
        time.sleep(3.0)
        assert largest_commanded(keystore, None, 0.5) < 0.01  # refused by DDS: neutral
        assert largest_commanded(keystore, PUBLISHER, 0.5) > 0.3  # enrolled: followed
    finally:
        driver.terminate()
        driver.wait(timeout=30)
