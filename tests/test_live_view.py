"""Watching a session: the live Foxglove bridge during a simulated demo, seen by a WebSocket
client written from the protocol (tests/foxglove_ws_client.py), decoded with rosbags from
the schemas the server advertised; the recording's TF tree, odometry and layouts, decoded
with rosbags from the recording's own schemas."""

import json
import math
import re
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import yaml
from foxglove_ws_client import SUBPROTOCOLS, WatchingClient
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from swimmer_bringup.view import layouts

pytestmark = [pytest.mark.ros, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[1]
SHARE = ROOT / 'ros_ws' / 'install' / 'swimmer_bringup' / 'share' / 'swimmer_bringup'
SESSION = yaml.safe_load((SHARE / 'config' / 'session_sim_3link.yaml').read_text())['session']
MOCAP_RATE = SESSION['hardware']['sim']['mocap_rate']  # [Hz]
SETPOINT_RATE = SESSION['nodes']['gait_generator']['rate']  # [Hz]
ROBOT = yaml.safe_load((SHARE / 'config' / 'robot_3link.yaml').read_text())['robot']
LINKS = [link['name'] for link in ROBOT['links']]
NS = 'swimmer'
STATE, SETPOINTS, PREDICTION = f'/{NS}/state', f'/{NS}/joint_setpoints', f'/{NS}/prediction'
WATCHED = (STATE, SETPOINTS, '/tf', '/tf_static')
WINDOW = 5.0  # [s] of live state, setpoints and TF the client watches, after
SETTLING = 3.0  # [s] of start-up: the data topics' history arrives at once (one burst)
TIMEOUT = 120.0
# Of the recorded messages the live client must get. Seen on this 2-core machine at load
# 6-15: state 95-100 %, /tf 83-100 % (the losses are not yet explained: see the report).
LIVE_SHARE = 0.8


@pytest.fixture(scope='module')
def demo(tmp_path_factory):
    """The demo (3 cycles of 2 s), its live view watched while it swims, then its recording."""
    runs = tmp_path_factory.mktemp('runs')
    command = [sys.executable, '-m', 'swimmer_bringup.experiments.demo', '--cycles', '3']
    command += ['--set', 'gait.frequency=0.5', '--set', 'foxglove.port=0', '--runs', str(runs)]
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        lines = []
        for line in proc.stdout:
            lines.append(line)
            if match := re.search(r'foxglove_bridge: serving (ws://\S+)', line):
                break
        assert match, ''.join(lines)
        client = WatchingClient(match.group(1), lambda topic: topic in WATCHED).start()
        deadline = time.monotonic() + TIMEOUT
        while time.monotonic() < deadline and proc.poll() is None:
            streams = [client.received.get(topic, []) for topic in (STATE, SETPOINTS, '/tf')]
            if all(s and s[-1].receipt - s[0].receipt >= SETTLING + WINDOW for s in streams):
                break
            time.sleep(0.1)
        client.stop()
        out, _ = proc.communicate(timeout=TIMEOUT)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    output = ''.join(lines) + out
    assert proc.returncode == 0, output
    recording = Path(re.search(r'demo: recording +(\S+)', output).group(1))
    return SimpleNamespace(client=client, recording=recording, output=output)


@pytest.fixture(scope='module')
def recorded(demo):
    """Every message of the recording by topic, decoded by rosbags: [(log_time, message)]."""
    by_topic = defaultdict(list)
    types = {}
    with AnyReader([demo.recording], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        for connection in reader.connections:
            types[connection.topic] = connection.msgtype
        for connection, log_time, raw in reader.messages():
            by_topic[connection.topic].append(
                (log_time, reader.deserialize(raw, connection.msgtype))
            )
    return SimpleNamespace(messages=by_topic, types=types)


def decoder(channel: dict):
    """A CDR decoder for a channel, from its advertised ros2msg schema alone (rosbags)."""
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(channel['schema'], channel['schemaName']))
    return lambda payload: store.deserialize_cdr(payload, channel['schemaName'])


def seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def test_the_demo_prints_its_live_view_url(demo):
    assert re.search(r'session: foxglove_bridge: serving ws://127\.0\.0\.1:\d+', demo.output)


def test_every_recorded_topic_is_served_with_its_recorded_schema(demo):
    client = demo.client
    assert client.subprotocol in SUBPROTOCOLS
    assert client.server_info['op'] == 'serverInfo'
    served = {channel['topic']: channel for channel in client.channels.values()}
    with AnyReader([demo.recording], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        recorded = {c.topic: c for c in reader.connections}
    # Every topic of the session by the time the client left; the recording has them all.
    for topic in (*WATCHED, PREDICTION, f'/{NS}/odometry', f'/{NS}/cycles', '/diagnostics'):
        assert topic in served, topic
    for topic, channel in served.items():
        assert topic in recorded, topic
        assert channel['encoding'] == 'cdr' and channel['schemaEncoding'] == 'ros2msg'
        assert channel['schemaName'] == recorded[topic].msgtype
        assert channel['schema'] == recorded[topic].msgdef.data, topic


def steady(received: list) -> list:
    """What arrived after the start-up burst (best-effort by design: a burst may be cut)."""
    return [r for r in received if r.receipt >= received[0].receipt + SETTLING]


def test_watched_channels_decode_at_the_session_rates(demo, recorded):
    client = demo.client
    channels = {channel['topic']: channel for channel in client.subscribed.values()}
    assert set(channels) == set(WATCHED)
    for topic, rate in ((STATE, MOCAP_RATE), (SETPOINTS, SETPOINT_RATE)):
        received = steady(client.received[topic])
        decode = decoder(channels[topic])
        stamps = np.array([seconds(decode(r.payload).header.stamp) for r in received])
        # Non-decreasing: the mocap's first frames can share a stamp (its clock settling).
        assert np.all(np.diff(stamps) >= 0), topic
        assert received[-1].receipt - received[0].receipt >= WINDOW - 1.0
        # At the session's rate: the typical interval is its period (a loaded machine's
        # simulated pool skips frames now and then; those gaps are in the recording too).
        assert np.median(np.diff(stamps)) == pytest.approx(1 / rate, rel=0.02), topic
        # And (almost) nothing lost on the way, against what the recorder got in that time: a
        # viewer too slow to keep up loses its oldest messages by design (the server's
        # per-client backlog), and on a machine loaded 6x over the test's client is slow.
        kept = [
            seconds(m.header.stamp)
            for _, m in recorded.messages[topic]
            if stamps[0] <= seconds(m.header.stamp) <= stamps[-1]
        ]
        assert len(stamps) >= LIVE_SHARE * len(kept), topic
    state = decoder(channels[STATE])(client.received[STATE][-1].payload)
    assert [len(state.links), len(state.joint_angles)] == [len(LINKS), len(LINKS) - 1]
    tf = decoder(channels['/tf'])
    measured, predicted = [], []
    for r in steady(client.received['/tf']):
        transforms = tf(r.payload).transforms
        children = [t.child_frame_id for t in transforms]
        stamp = seconds(transforms[0].header.stamp)
        if f'{NS}/body' in children:
            assert children == [f'{NS}/body'] + [f'{NS}/{name}' for name in LINKS]
            measured.append(stamp)
        else:
            assert children == [f'{NS}/predicted/body'] + [
                f'{NS}/predicted/{name}' for name in LINKS
            ]
            predicted.append(stamp)
    for stamps in (measured, predicted):
        assert len(stamps) > 1, (len(measured), len(predicted), len(client.received['/tf']))
        assert stamps[-1] - stamps[0] >= WINDOW - 1.0
        assert np.median(np.diff(stamps)) == pytest.approx(1 / MOCAP_RATE, rel=0.02)
    for stamps, body in ((measured, f'{NS}/body'), (predicted, f'{NS}/predicted/body')):
        kept = [
            m
            for _, m in recorded.messages['/tf']
            if m.transforms[0].child_frame_id == body
            and stamps[0] <= seconds(m.transforms[0].header.stamp) <= stamps[-1]
        ]
        assert len(stamps) >= LIVE_SHARE * len(kept), body
    (static,) = [tf(r.payload) for r in client.received['/tf_static']]
    (mocap,) = static.transforms
    assert (mocap.header.frame_id, mocap.child_frame_id) == ('pool', 'mocap')
    # Motive's Y-up frame in the pool's z-up: +90 degrees about x.
    q = mocap.transform.rotation
    assert (q.x, q.y, q.z, q.w) == pytest.approx((math.sqrt(0.5), 0, 0, math.sqrt(0.5)))


def planar(transform) -> np.ndarray:
    t, q = transform.translation, transform.rotation
    assert abs(q.x) < 1e-12 and abs(q.y) < 1e-12  # a planar rotation about z
    return np.array([t.x, t.y, 2 * math.atan2(q.z, q.w)])


def compose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    c, s = math.cos(a[2]), math.sin(a[2])
    return np.array([a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2]])


def wrapped(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def test_recorded_tf_is_one_tree_from_the_pool_to_every_link(recorded):
    assert recorded.types['/tf'] == recorded.types['/tf_static'] == 'tf2_msgs/msg/TFMessage'
    static = {
        t.child_frame_id: t.header.frame_id
        for _, msg in recorded.messages['/tf_static']
        for t in msg.transforms
    }
    edges = defaultdict(dict)  # stamp -> child -> (parent, planar pose)
    for _, msg in recorded.messages['/tf']:
        for t in msg.transforms:
            child = edges[(t.header.stamp.sec, t.header.stamp.nanosec)]
            assert t.child_frame_id not in child, 'a frame with two transforms at one stamp'
            child[t.child_frame_id] = (t.header.frame_id, planar(t.transform))
    measured = [f'{NS}/{name}' for name in LINKS]
    predicted = [f'{NS}/predicted/{name}' for name in LINKS]
    # The recorder joins each topic on its own (its graph scan, then the match): the file's
    # first transforms can come before its first state or after it, and can hold the
    # predicted chain alone (the model answers a few ms after the state). Compared from where
    # the file has both.
    stamps = {(m.header.stamp.sec, m.header.stamp.nanosec) for _, m in recorded.messages[STATE]}
    first = max(
        min(stamp for stamp, frames in edges.items() if f'{NS}/body' in frames), min(stamps)
    )
    edges = {stamp: frames for stamp, frames in edges.items() if stamp >= first}
    assert len(edges) > 500  # 5 s of states
    with_prediction = 0
    for stamp, frames in edges.items():
        parents = {**static, **{child: parent for child, (parent, _) in frames.items()}}
        wanted = measured + (predicted if f'{NS}/predicted/body' in frames else [])
        with_prediction += f'{NS}/predicted/body' in frames
        for frame in wanted:
            path = [frame]
            while path[-1] != 'pool':
                assert path[-1] in parents, f'{frame} is not connected to pool at {stamp}'
                path.append(parents[path[-1]])
                assert len(path) <= 4, f'a loop above {frame}'
    # Every recorded state's stamp from there to the last transforms has its transforms (a
    # repeated stamp once): data streams are volatile, so states the bridge sent before the
    # frames node matched it (discovery, while the swimmer still rests) have none. At the
    # stop, the last state or two can reach the recorder and not the frames node's recorded
    # transforms, or the other way round.
    stamps = {s for s in stamps if s >= first}
    last = max(edges)
    assert {s for s in stamps if s <= last} <= set(edges)
    assert len({s for s in stamps if s > last}) <= 2 and len(set(edges) - stamps) <= 2
    drawn = [stamp for stamp, frames in edges.items() if f'{NS}/predicted/body' in frames]
    predicted_stamps = {
        (m.header.stamp.sec, m.header.stamp.nanosec) for _, m in recorded.messages[PREDICTION]
    }
    # Every prediction from the first drawn on is drawn, once a stamp (volatile, as above),
    # but for the model's flush at shutdown, whose transforms can come after the recorder
    # stopped (the frames node stops with it): a fraction of a second of predictions.
    expected = len({s for s in predicted_stamps if s >= min(drawn)})
    assert expected - 10 <= with_prediction <= expected

    # The chains give back what the mocap measured and what the model predicted.
    states = {(m.header.stamp.sec, m.header.stamp.nanosec): m for _, m in recorded.messages[STATE]}
    predictions = {
        (m.header.stamp.sec, m.header.stamp.nanosec): m for _, m in recorded.messages[PREDICTION]
    }
    shape_error = []
    for stamp, frames in edges.items():
        if stamp not in states:
            continue  # a last state the recorder did not get (above)
        state = states[stamp]
        body = frames[f'{NS}/body'][1]
        for name, link in zip(LINKS, state.links, strict=True):
            pose = compose(body, frames[f'{NS}/{name}'][1])
            assert pose[:2] == pytest.approx([link.x, link.y], abs=1e-9)
            assert wrapped(pose[2] - link.yaw) == pytest.approx(0.0, abs=1e-9)
        if f'{NS}/predicted/body' in frames:
            p = predictions[stamp].predicted
            np.testing.assert_allclose(
                frames[f'{NS}/predicted/body'][1], [p.x, p.y, p.theta], rtol=0, atol=1e-9
            )
            # The predicted shape is the kinematic chain at the measured joint angles: it
            # matches the mocap's link frames relative to the body (the pool is noise-free).
            for name in LINKS:
                difference = frames[f'{NS}/predicted/{name}'][1] - frames[f'{NS}/{name}'][1]
                shape_error.append(np.abs([*difference[:2], wrapped(difference[2])]))
    assert np.all(np.max(shape_error, axis=0) < 1e-3)  # [m, m, rad]


def test_recorded_odometry_matches_the_state_and_the_model(recorded):
    assert recorded.types[f'/{NS}/odometry'] == 'nav_msgs/msg/Odometry'
    states = {(m.header.stamp.sec, m.header.stamp.nanosec): m for _, m in recorded.messages[STATE]}
    odometry = recorded.messages[f'/{NS}/odometry']
    first = max(min((o.header.stamp.sec, o.header.stamp.nanosec) for _, o in odometry), min(states))
    after = [o for _, o in odometry if (o.header.stamp.sec, o.header.stamp.nanosec) >= first]
    assert len(after) >= len([s for s in states if s >= first]) - 2  # see the TF test
    measured_twist, predicted_twist = {}, {}
    for _, odo in odometry:
        stamp = (odo.header.stamp.sec, odo.header.stamp.nanosec)
        if stamp not in states:
            continue  # a last state the recorder did not get (see the TF test)
        state = states[stamp]
        assert (odo.header.frame_id, odo.child_frame_id) == ('pool', f'{NS}/body')
        p, b = odo.pose.pose, state.body_pose
        assert [p.position.x, p.position.y] == pytest.approx([b.x, b.y], abs=1e-12)
        assert wrapped(2 * math.atan2(p.orientation.z, p.orientation.w) - b.theta) == (
            pytest.approx(0.0, abs=1e-9)
        )
        v = odo.twist.twist
        measured_twist[stamp] = [v.linear.x, v.linear.y, v.angular.z]
        w = state.body_velocity
        np.testing.assert_array_equal(measured_twist[stamp], [w.linear.x, w.linear.y, w.angular.z])
    for _, odo in recorded.messages[f'/{NS}/predicted/odometry']:
        assert odo.child_frame_id == f'{NS}/predicted/body'
        v = odo.twist.twist
        predicted_twist[(odo.header.stamp.sec, odo.header.stamp.nanosec)] = [
            v.linear.x,
            v.linear.y,
            v.angular.z,
        ]
    # The model fed the measured shape predicts the body's velocity in the perfect pool:
    # its twist (differenced from the predicted poses) follows the measured twist. Median,
    # not RMS: where the mocap dropped frames the held prediction catches up in one step.
    # Where both differences span one mocap frame (a loaded machine's pool skips frames; the
    # held prediction then catches up in one step).
    frame = {stamp: state.frame_number for stamp, state in states.items()}
    common = sorted(set(measured_twist) & set(predicted_twist))
    common = [
        now
        for before, now in zip(common, common[1:], strict=False)
        if frame[now] == frame[before] + 1
    ]
    measured = np.array([measured_twist[s] for s in common])
    predicted = np.array([predicted_twist[s] for s in common])
    finite = np.all(np.isfinite(measured), axis=1)  # the first states have no velocity yet
    assert finite.sum() > 500
    measured, predicted = measured[finite], predicted[finite]
    rms = np.sqrt(np.mean(measured**2, axis=0))
    # 5 %: the prediction is differenced over header stamps, the measured twist over the
    # tracker's own clock; on a loaded machine the stamps jitter (0.2 % seen at load 5, 2.5-3.5 %
    # at load 12-15).
    error = np.median(np.abs(predicted - measured), axis=0)
    assert np.all(error < 0.05 * rms), (error, rms)


def test_recorded_path_and_pool_walls(recorded):
    path = recorded.messages[f'/{NS}/path'][-1][1]
    assert path.header.frame_id == 'pool' and len(path.poses) >= 10
    states = [m for _, m in recorded.messages[STATE]]
    xs = [m.body_pose.x for m in states]
    assert min(xs) - 1e-9 <= path.poses[-1].pose.position.x <= max(xs) + 1e-9
    (walls,) = recorded.messages[f'/{NS}/pool_walls']
    (marker,) = walls[1].markers
    corners = {(round(p.x, 6), round(p.y, 6)) for p in marker.points}
    mocap = yaml.safe_load((SHARE / 'config' / 'mocap_3link.yaml').read_text())['mocap']
    length, width = mocap['pool']['length'], mocap['pool']['width']
    assert corners == {(0, 0), (length, 0), (length, width), (0, width)}
    # The swimmer swam inside the walls.
    assert all(0 < m.body_pose.x < length and 0 < m.body_pose.y < width for m in states)


RENDERED_3D = {
    'visualization_msgs/msg/MarkerArray',
    'nav_msgs/msg/Path',
    'nav_msgs/msg/Odometry',
}


def resolve(message, path: str):
    """A Foxglove message path's value ('a.b[2].c') in a decoded message."""
    value = message
    for name, index in re.findall(r'(\w+)(?:\[(\d+)\])?', path):
        value = getattr(value, name)
        if index:
            value = value[int(index)]
    return value


def test_committed_layouts_are_the_generated_ones(tmp_path):
    for generated in layouts.write(tmp_path):
        shipped = SHARE / 'layouts' / generated.name
        assert shipped.read_text() == generated.read_text(), generated.name
        assert (ROOT / 'swimmer_bringup' / 'layouts' / generated.name).read_text() == (
            generated.read_text()
        )


def test_every_layout_panel_reads_what_the_demo_recorded(recorded):
    layout = json.loads((SHARE / 'layouts' / 'swimmer_3link.foxglove.json').read_text())
    used = layouts.panel_topics(layout)
    assert set(used) == {
        '3D!swimmer',
        'Plot!x',
        'Plot!y',
        'Plot!yaw',
        'Plot!joints',
        'Plot!dx',
        'DiagnosticSummary!diagnostics',
    }
    for panel, pairs in used.items():
        assert pairs, panel
        for topic, field in pairs:
            assert recorded.messages.get(topic), f'{panel}: {topic} is not in the recording'
            message = recorded.messages[topic][-1][1]
            if field:
                value = resolve(message, field)
                assert isinstance(value, (int, float)) and math.isfinite(value), (panel, field)
            elif panel.startswith('3D!'):
                assert recorded.types[topic] in RENDERED_3D, (panel, topic)
            else:
                assert recorded.types[topic] == 'diagnostic_msgs/msg/DiagnosticArray'
    three_d = layout['configById']['3D!swimmer']
    frames = {t.header.frame_id for _, m in recorded.messages['/tf'] for t in m.transforms}
    assert three_d['followTf'] in frames
    # The 5-link layout: the same panels, one measured and one setpoint series per joint.
    robot5 = yaml.safe_load((SHARE / 'config' / 'robot_5link.yaml').read_text())['robot']
    five = json.loads((SHARE / 'layouts' / 'swimmer_5link.foxglove.json').read_text())
    assert set(five['configById']) == set(layout['configById'])
    assert len(five['configById']['Plot!joints']['paths']) == 2 * len(robot5['joints'])


RVIZ_TYPES = {
    'rviz_default_plugins/MarkerArray': 'visualization_msgs/msg/MarkerArray',
    'rviz_default_plugins/Path': 'nav_msgs/msg/Path',
}


def test_rviz_config_reads_what_the_demo_recorded(recorded):
    config = yaml.safe_load((SHARE / 'layouts' / 'swimmer.rviz').read_text())
    manager = config['Visualization Manager']
    assert manager['Global Options']['Fixed Frame'] == 'pool'
    classes = [display['Class'] for display in manager['Displays']]
    assert 'rviz_default_plugins/TF' in classes
    for display in manager['Displays']:
        if 'Topic' in display:
            topic = display['Topic']['Value']
            assert recorded.types.get(topic) == RVIZ_TYPES[display['Class']], topic


BENCH = ROOT / 'tests' / 'bench' / 'bench_command_path.py'
PERIOD_TOLERANCE = 0.02  # mean frame period within 2 % of the driver's


def command_path(*flags: str) -> dict:
    result = subprocess.run(
        [sys.executable, str(BENCH), '--duration', '6', *flags],
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    return json.loads(result.stdout)


def test_a_watched_bridge_leaves_the_command_path_whole():
    # The jitter the bridge adds is a benchmark figure (tests/bench/bench_command_path.py
    # --foxglove prints it); what a user relies on is that, watched, every frame still goes
    # out as the driver wrote it, carrying its setpoint, on the driver's period.
    on = command_path('--foxglove')
    bridge = on['foxglove_bridge']
    print(json.dumps({'jitter': on['jitter'], 'foxglove_bridge': bridge}))
    # The bridge really worked: the client got the servo frames and the setpoints.
    assert bridge['client_topics'].get('/swimmer/servo_frames', 0) > 0.5 * on['frames']
    assert bridge['client_topics'].get('/swimmer/joint_setpoints', 0) > 0
    assert on['echo_equals_wire'] and on['matched'] >= 0.95 * on['setpoints']
    period = on['frame_period_ms']
    assert abs(on['mean_frame_period_ms'] - period) <= PERIOD_TOLERANCE * period


def test_replay_serves_the_recording_through_the_bridge(demo, spawn):
    watched = (STATE, '/tf')
    replay = spawn(
        sys.executable,
        '-m',
        'swimmer_bringup.nodes.replay',
        '--ros-args',
        '-p',
        f'file:={demo.recording}',
        '-p',
        f'topics:={json.dumps(list(watched))}',
        '-p',
        'rate:=5.0',
        '-p',
        'delay:=3.0',  # s for the client to subscribe before the first message
        '-p',
        'foxglove:=true',
        '-p',
        'foxglove_port:=0',
    )
    url = None
    for line in replay.stdout:
        if match := re.search(r'replay: serving (ws://\S+)', line):
            url = match.group(1)
            break
    assert url, 'replay announced no server'
    client = WatchingClient(url, lambda topic: topic in watched).start()
    out, _ = replay.communicate(timeout=TIMEOUT)
    assert replay.returncode == 0, out
    client.stop()
    with AnyReader([demo.recording], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        connections = [c for c in reader.connections if c.topic in watched]
        recorded = defaultdict(list)
        for connection, log_time, raw in reader.messages(connections=connections):
            recorded[connection.topic].append((log_time, bytes(raw)))
    for topic in watched:
        got = [(r.timestamp, r.payload) for r in client.received[topic]]
        # Every message, in order, byte for byte, stamped with its recorded log time.
        assert got == recorded[topic], topic
