"""The recorder's file, writer options and metadata records, with a fake clock: no DDS."""

import time
from pathlib import Path

import pytest
import yaml

from swimmer_bringup.recording.parameters import RecorderParams
from swimmer_bringup.recording.recorder_setup import (
    SetupError,
    config_files,
    config_metadata,
    metadata_records,
    output_path,
    writer_options,
)

ROBOT = Path(__file__).resolve().parents[1] / 'config' / 'robot_5link.yaml'


def params(**values) -> dict:
    return {**RecorderParams().model_dump(), **values}


class Lines(list):
    """A logger that keeps its info lines."""

    def info(self, text: str) -> None:
        self.append(text)


class FakeClock:
    """Monotonic seconds that move by what each question to a node took."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_writer_options_from_seconds_and_mb():
    options = writer_options(
        params(chunk_duration=0.5, split_size_mb=0.02, split_duration=2.0, compression='lz4')
    )
    assert options.chunk_duration == 500_000_000 and options.split_duration == 2_000_000_000
    assert options.split_size == 20_000 and options.compression == 'lz4' and options.split
    assert not writer_options(params()).split


def test_bad_options_and_config_files_are_refused_in_one_line(tmp_path):
    with pytest.raises(SetupError, match="compression 'brotli'"):
        writer_options(params(compression='brotli'))
    with pytest.raises(SetupError, match='cannot read /nonexistent/session.yaml'):
        config_metadata('/nonexistent/session.yaml')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('a: [1,\n')
    with pytest.raises(SetupError, match=f'{bad} is not YAML'):
        config_metadata(str(bad))


def test_output_defaults_to_a_dated_name_here():
    fixed = time.struct_time((2026, 3, 4, 5, 6, 7, 2, 63, 0))
    assert output_path('', lambda: fixed) == Path('recording_20260304_050607.mcap')
    assert output_path('run/session.mcap') == Path('run/session.mcap')


def test_metadata_holds_the_configs_given_and_the_runs_identity(tmp_path):
    session = tmp_path / 'session.yaml'
    session.write_text('session:\n  name: recorder test\n  gait: {frequency: 0.5}\n')
    asked = []
    metadata = metadata_records(
        params(session_file=str(session), robot_config=str(ROBOT), run_id='r1'),
        lambda *question: asked.append(question) or '',
        Lines(),
        '/swimmer',
        63,
    )
    assert metadata['session'] == {'path': str(session), 'yaml': session.read_text()}
    assert metadata['robot'] == {'path': str(ROBOT), 'yaml': ROBOT.read_text()}
    robot_name = yaml.safe_load(ROBOT.read_text())['robot']['name']
    assert metadata['run'] == {
        'run_id': 'r1',
        'session': 'recorder test',
        'robot': robot_name,
        'namespace': '/swimmer',
        'domain_id': '63',
    }
    assert asked == []  # a robot config given: the running nodes are not asked
    assert sorted(metadata) == ['robot', 'run', 'session']


def test_a_standalone_recorder_takes_the_configs_from_the_running_nodes():
    clock = FakeClock()
    answers = {('mocap_bridge', 'robot_config'): '/robots/five.yaml'}
    asked, logged = [], Lines()

    def ask(node: str, parameter: str, timeout: float) -> str:
        asked.append((node, parameter, timeout))
        clock.now += 0.4  # each question takes 0.4 s
        return answers.get((node, parameter), '')

    files = config_files(params(config_wait=1.0), ask, logged, clock)
    assert files == {'robot': '/robots/five.yaml'}
    assert 'servos' not in files and 'session' not in files  # no such node running
    # the model is asked first, then the mocap bridge; one deadline for all questions
    assert asked == [
        ('model', 'robot_config', 1.0),
        ('mocap_bridge', 'robot_config', pytest.approx(0.6)),
        ('servo_driver', 'calibration', pytest.approx(0.2)),
        ('mocap_bridge', 'mocap_config', 0.0),
    ]
    assert logged == ["metadata 'robot': /robots/five.yaml (from the running nodes)"]
    assert config_files(params(config_wait=0.0), ask, logged, clock) == {}
    assert len(asked) == 4  # config_wait 0: nobody asked
