"""set_gait refuses what the session file refuses, in the same words.

The gait generator runs with the parameters the shipped 3-link session gives it (robot,
the limits in force, servo bandwidth, setpoint rate). Each bad gait goes to the session
loader as `--set` overrides and to the running node as a set_gait request: both must refuse
it, and the words after the key (`gait.frequency: ...`) must be the same. A good gait is
accepted by both.
"""

import json
import sys
from pathlib import Path

import pytest
import rclpy
import yaml
from rclpy.executors import SingleThreadedExecutor
from swimmer_msgs.msg import Gait
from swimmer_msgs.srv import SetGait

from swimmer_bringup.session.description import Endpoints, SessionError, load
from swimmer_model.gaits.families import GAIT_FAMILIES

SESSION = (
    Path(__file__).resolve().parents[1] / 'swimmer_bringup' / 'config' / 'session_sim_3link.yaml'
)
TIMEOUT = 30.0  # [s] discovery and a service call on a loaded machine
GOOD = {'family': 'harmonic_3link', 'amplitude': 0.6, 'phase': 0.25, 'frequency': 0.5}
BAD = {
    'aliasing or range': {'frequency': 100.0},
    'beyond the servo bandwidth': {'frequency': 3.0, 'amplitude': 0.1},
    'beyond the rate limit': {'frequency': 1.5, 'amplitude': 0.78},
    'beyond the joint limits': {'amplitude': 1.3},
    'offset beyond the joint limits': {'offset': 0.7},
    'ramp of 0 cycles': {'ramp_cycles': 0},
    'negative amplitude': {'amplitude': -0.1},
    'per-joint list for the 3-link gait': {'amplitudes': [0.1, 0.1]},
    'wave with an offset': {'family': 'travelling_wave', 'offset': 0.1},
}


def session_words(gait: dict) -> str:
    """The session loader's line for the good gait changed by `gait`, from the key on
    (`gait.frequency: ...`)."""
    overrides = [f'gait.{k}={json.dumps(v)}' for k, v in {**GOOD, **gait}.items()]
    with pytest.raises(SessionError) as info:
        load(SESSION, overrides)
    (line,) = str(info.value).splitlines()
    return line[line.index('session.gait.') + len('session.') :]


def request(gait: dict) -> SetGait.Request:
    values = {**GOOD, 'ramp_cycles': 1, **gait}
    family = GAIT_FAMILIES.index(values.pop('family'))
    message = Gait(family=family, **{k: v for k, v in values.items()})
    return SetGait.Request(command=SetGait.Request.COMMAND_SET, gait=message)


@pytest.fixture
def set_gait(spawn, tmp_path):
    """A gait generator started with the session's parameters; call(request) -> response."""
    spec = {s.name: s for s in load(SESSION).node_specs(Endpoints('unused', 'unused'))}
    # the test is the lab console here: an outside caller the session would refuse
    parameters = dict(
        spec['gait_generator'].parameters, autostart=False, allow_external_commands=True
    )
    params = tmp_path / 'gait_generator.yaml'
    params.write_text(yaml.safe_dump({'/swimmer/gait_generator': {'ros__parameters': parameters}}))
    spawn(
        sys.executable,
        '-m',
        'swimmer_model.nodes.gait_generator',
        '--ros-args',
        '-r',
        '__ns:=/swimmer',
        '--params-file',
        params,
    )
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('set_gait_rules_test', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    client = node.create_client(SetGait, '/swimmer/set_gait')
    assert client.wait_for_service(timeout_sec=TIMEOUT)

    def call(req: SetGait.Request) -> SetGait.Response:
        future = client.call_async(req)
        executor.spin_until_future_complete(future, timeout_sec=TIMEOUT)
        assert future.done()
        return future.result()

    yield call
    executor.shutdown()
    node.destroy_node()
    rclpy.shutdown(context=context)


@pytest.mark.ros
def test_set_gait_refuses_what_the_session_refuses_in_the_same_words(set_gait):
    for case, gait in BAD.items():
        expected = session_words(gait)
        response = set_gait(request(gait))
        assert not response.accepted, case
        assert response.message.startswith('set_gait: gait.'), response.message
        assert response.message.removeprefix('set_gait: ') == expected, case
    load(SESSION, [f'gait.{k}={v}' for k, v in GOOD.items()])  # the good gait passes both
    accepted = set_gait(request({}))
    assert accepted.accepted and accepted.gait_id, accepted.message
    unknown = set_gait(SetGait.Request(command=9))
    assert not unknown.accepted and unknown.message.startswith('set_gait: command: 9 ')
