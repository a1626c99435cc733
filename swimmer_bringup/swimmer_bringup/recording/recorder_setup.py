"""What the recorder writes besides messages: its file, the writer's options, the metadata.

The session description and the robot, servo and mocap configs go in as metadata records
'session', 'robot', 'servos' and 'mocap' ({path, yaml}); a config not given as a parameter is
taken, when no robot config is given, from the running stack's nodes (model, servo_driver,
mocap_bridge) if they answer within config_wait: so a standalone recording of a running
session can be reported. The run's identity goes in as 'run' (run_id, session, robot,
namespace, domain_id).

Pure: the node answers the questions to the running nodes (ask) and gives the clock.
"""

import time
from collections.abc import Callable, Mapping
from pathlib import Path

import yaml

from swimmer_model.control.log import Log
from swimmer_model.recording.writer import WriterOptions
from swimmer_model.units import BYTES_PER_MB, NS_PER_S

# Which running node's parameter holds each config when the recorder is not given it.
CONFIG_SOURCES = {
    'robot': (('model', 'robot_config'), ('mocap_bridge', 'robot_config')),
    'servos': (('servo_driver', 'calibration'),),
    'mocap': (('mocap_bridge', 'mocap_config'),),
}
# ask(node, parameter, timeout [s]): the node's string parameter, '' if it does not answer.
Ask = Callable[[str, str, float], str]


class SetupError(ValueError):
    """The recorder cannot start as configured: the one-line reason."""


def output_path(output: str, now: Callable[[], time.struct_time] = time.localtime) -> Path:
    """The recording file: the one given, else recording_<date>_<time>.mcap here."""
    return Path(output or time.strftime('recording_%Y%m%d_%H%M%S.mcap', now()))


def writer_options(p: Mapping) -> WriterOptions:
    """The writer's options from the recorder's parameters (seconds and MB as given)."""
    try:
        return WriterOptions(
            chunk_size=p['chunk_size'],
            chunk_duration=int(p['chunk_duration'] * NS_PER_S),
            compression=p['compression'],
            split_size=int(p['split_size_mb'] * BYTES_PER_MB),
            split_duration=int(p['split_duration'] * NS_PER_S),
        )
    except ValueError as error:
        raise SetupError(str(error)) from None


def config_files(
    p: Mapping, ask: Ask, log: Log, clock: Callable[[], float] = time.monotonic
) -> dict[str, str]:
    """Metadata name -> config file: the parameters, else the running nodes' own (each node
    asked while config_wait seconds from the first question last)."""
    files = {
        'session': p['session_file'],
        'robot': p['robot_config'],
        'servos': p['servo_config'],
        'mocap': p['mocap_config'],
        'preflight': p['preflight_file'],
    }
    # A standalone recorder (no robot given) asks the running stack for its configs.
    if not files['robot'] and p['config_wait'] > 0:
        deadline = clock() + p['config_wait']
        for name in [name for name in CONFIG_SOURCES if not files[name]]:
            for node, parameter in CONFIG_SOURCES[name]:
                path = ask(node, parameter, max(deadline - clock(), 0.0))
                if path:
                    log.info(f'metadata {name!r}: {path} (from the running nodes)')
                    files[name] = path
                    break
    return {name: path for name, path in files.items() if path}


def config_metadata(path: str) -> dict[str, str]:
    """A config file as a metadata record: its absolute path and YAML text (checked)."""
    try:
        text = Path(path).read_text()
        yaml.safe_load(text)
    except OSError as error:
        raise SetupError(f'cannot read {path}: {error.strerror}') from None
    except yaml.YAMLError as error:
        raise SetupError(f'{path} is not YAML: {getattr(error, "problem", error)}') from None
    return {'path': str(Path(path).resolve()), 'yaml': text}


def run_metadata(
    metadata: Mapping[str, Mapping[str, str]], run_id: str, namespace: str, domain_id: int
) -> dict[str, str]:
    """Who recorded: the run id, session and robot names, namespace and domain."""

    def name(record: str, section: str) -> str:
        document = yaml.safe_load(metadata.get(record, {}).get('yaml', '')) or {}
        return str((document.get(section) or {}).get('name', ''))

    return {
        'run_id': run_id,
        'session': name('session', 'session'),
        'robot': name('robot', 'robot'),
        'namespace': namespace,
        'domain_id': str(domain_id),
    }


def metadata_records(
    p: Mapping, ask: Ask, log: Log, namespace: str, domain_id: int
) -> dict[str, dict[str, str]]:
    """Every metadata record of a recording: the configs, then 'run'."""
    metadata = {name: config_metadata(path) for name, path in config_files(p, ask, log).items()}
    metadata['run'] = run_metadata(metadata, p['run_id'], namespace, domain_id)
    return metadata
