"""The simulated hardware's own file (sim/configuration.py): written and read back, the
robot, calibration and Motive bodies it loads, and its refusals in one line naming the
sim_hardware key. Pure: no process, no ports."""

from pathlib import Path

import pytest
import yaml

from swimmer_driver.sim.configuration import load_sim_setup, write_sim_config
from swimmer_driver.sim.hardware import SimHardware
from swimmer_driver.sim.schema import SimConfig, SimHardwareSection
from swimmer_model.config.gait import GaitConfig
from swimmer_model.config.schema import ConfigError

CONFIG = Path(__file__).resolve().parents[2] / 'swimmer_bringup' / 'config'
GAIT = GaitConfig(
    family='harmonic_3link', amplitude=0.78, phase=0.25, frequency=0.25, ramp_cycles=1
)


def section(**changes) -> SimHardwareSection:
    values = {
        'robot': str(CONFIG / 'robot_3link.yaml'),
        'servos': str(CONFIG / 'servos_3link.yaml'),
        'mocap': str(CONFIG / 'mocap_3link.yaml'),
        'settings': SimConfig(mocap_rate=120.0),
        'gait': GAIT,
        'serial_tcp_port': 0,
        'natnet_port': 0,
    }
    return SimHardwareSection(**{**values, **changes})


def one_line(error: pytest.ExceptionInfo) -> str:
    (line,) = str(error.value).splitlines()
    return line


def test_the_written_file_reads_back_as_the_setup(tmp_path):
    path = write_sim_config(section(), tmp_path / 'sim.yaml')
    assert list(yaml.safe_load(path.read_text())) == ['sim_hardware']
    setup = load_sim_setup(path)
    assert setup.source == str(path.resolve())
    assert setup.robot.joint_names == ('joint_1', 'joint_2')
    assert setup.calibration.names == setup.robot.joint_names
    assert [(b.name, b.id) for b in setup.bodies] == [('link_1', 1), ('link_2', 2), ('link_3', 3)]
    assert setup.settings == SimConfig(mocap_rate=120.0) and setup.gait == GAIT
    assert (setup.serial_tcp_port, setup.natnet_port) == (0, 0)
    assert setup.up_axis and setup.pool.length > 0
    assert setup.rig == setup.settings.rig


def test_preset_keys_stay_resolved_through_the_file(tmp_path):
    lab = SimConfig.model_validate({'preset': 'lab', 'walls': {'friction': 0.0}})
    setup = load_sim_setup(write_sim_config(section(settings=lab), tmp_path / 'sim.yaml'))
    assert setup.settings == lab
    assert setup.settings.walls.enabled and setup.settings.walls.friction == 0.0


def test_a_session_description_is_not_its_file(tmp_path):
    """Only its own format: a session file names neither of its keys."""
    with pytest.raises(ConfigError) as error:
        load_sim_setup(CONFIG / 'session_sim_3link.yaml')
    missing, unknown = str(error.value).splitlines()
    assert missing.startswith(f'{CONFIG / "session_sim_3link.yaml"}: sim_hardware: missing')
    assert 'session: unknown key; allowed: keys sim_hardware' in unknown


@pytest.mark.parametrize(
    'change, key',
    [
        (lambda s: s.pop('servos'), 'sim_hardware.servos: missing'),
        (lambda s: s['settings'].update(pool_dleta=1), 'sim_hardware.settings.pool_dleta'),
        (lambda s: s.update(natnet_port=-1), 'sim_hardware.natnet_port'),
    ],
)
def test_a_bad_file_is_refused_in_one_line_naming_the_key(tmp_path, change, key):
    path = write_sim_config(section(), tmp_path / 'sim.yaml')
    document = yaml.safe_load(path.read_text())
    change(document['sim_hardware'])
    path.write_text(yaml.safe_dump(document))
    with pytest.raises(ConfigError) as error:
        load_sim_setup(path)
    assert key in one_line(error)


def test_the_rig_is_checked_against_the_calibration(tmp_path):
    rig = {'servos': {'joint_9': {'channel': 0, 'neutral': 1024.0, 'counts_per_rad': 587.0}}}
    settings = SimConfig.model_validate({'rig': rig})
    path = write_sim_config(section(settings=settings), tmp_path / 'sim.yaml')
    with pytest.raises(ConfigError) as error:
        load_sim_setup(path)
    assert 'sim_hardware.settings.rig.servos.joint_9: is not a joint' in one_line(error)


def test_a_calibration_of_other_joints_is_refused(tmp_path):
    path = write_sim_config(
        section(servos=str(CONFIG / 'servos_5link.yaml')), tmp_path / 'sim.yaml'
    )
    with pytest.raises(ConfigError) as error:
        load_sim_setup(path)
    assert 'sim_hardware.servos: servo calibration joints' in one_line(error)


def test_the_standalone_gait_needs_a_gait(tmp_path):
    setup = load_sim_setup(write_sim_config(section(gait=None), tmp_path / 'sim.yaml'))
    with pytest.raises(ConfigError) as error:
        SimHardware(setup, gait_standalone=True)
    assert 'sim_hardware.gait: missing' in one_line(error)
