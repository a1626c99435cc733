"""`python -m swimmer_model`: help, simulate, sweep, optimize, asymptotic, reproduce."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from swimmer_model.cli import main
from swimmer_model.gaits.families import ThreeLinkHarmonic
from swimmer_model.physics import se2
from swimmer_model.physics.batch import net_motion_three_link
from swimmer_model.physics.geometry import Swimmer
from swimmer_model.physics.simulate import net_motion
from swimmer_model.theory.reproduce import reproduce

CONFIG = Path(__file__).resolve().parents[2] / 'swimmer_bringup' / 'config'
SUMMARY_KEYS = {
    'three_link': {
        'eps_opt_at_phi_half_pi',
        'eps_opt_asymptotic',
        'phi_opt_at_eps_quarter_pi',
        'phi_opt_asymptotic_at_eps_quarter_pi',
        'eta_opt_at_eps_quarter_pi',
        'eta_opt_leading_order',
        'global_opt',
        'f1_over_L',
        'f2_over_L',
        'f3_over_L',
        'kappa_L_over_gamma',
    },
    'five_link': {'global_opt'},
}


def _run(args, capsys):
    code = main(args)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_module_entry_point_help():
    done = subprocess.run(
        [sys.executable, '-m', 'swimmer_model', '--help'],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 0
    for command in ('simulate', 'sweep', 'optimize', 'asymptotic', 'reproduce'):
        assert command in done.stdout


@pytest.mark.parametrize('command', ['simulate', 'sweep', 'optimize', 'asymptotic', 'reproduce'])
def test_every_subcommand_has_help(command, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main([command, '--help'])
    assert exit_info.value.code == 0
    assert 'usage:' in capsys.readouterr().out


def test_simulate_writes_trajectory_and_plot(tmp_path, capsys):
    code, out, _ = _run(
        [
            'simulate',
            '--eps',
            '1.0',
            '--phi',
            '1.5',
            '--gamma',
            '0.1',
            '--periods',
            '2',
            '--samples',
            '50',
            '--out',
            str(tmp_path),
        ],
        capsys,
    )
    assert code == 0 and 'per period' in out
    table = np.loadtxt(tmp_path / 'trajectory.csv', delimiter=',', skiprows=1)
    header = (tmp_path / 'trajectory.csv').read_text().splitlines()[0]
    assert header == 't,x,y,beta,theta_1,theta_2'
    assert table.shape == (101, 6)
    assert table[-1, 0] == pytest.approx(4 * math.pi)
    motion = net_motion(Swimmer.paper_three_link(), ThreeLinkHarmonic(1.0, 1.5, 0.1))
    step = np.array([motion.X, motion.Y, motion.dbeta])
    np.testing.assert_allclose(table[-1, 1:4], se2.compose(step, step), atol=1e-9)
    assert (tmp_path / 'trajectory.png').stat().st_size > 10_000


def test_simulate_robot_yaml_with_ramp(tmp_path, capsys):
    code, out, _ = _run(
        [
            'simulate',
            '--robot',
            str(CONFIG / 'robot_5link.yaml'),
            '--family',
            'travelling_wave',
            '--amplitude',
            '0.48',
            '--phi',
            str(-math.pi / 4),
            '--frequency',
            '0.25',
            '--ramp-cycles',
            '1',
            '--periods',
            '1',
            '--samples',
            '20',
            '--out',
            str(tmp_path),
        ],
        capsys,
    )
    table = np.loadtxt(tmp_path / 'trajectory.csv', delimiter=',', skiprows=1)
    assert code == 0 and table.shape == (61, 8)  # ramp in, one cycle, ramp out of 4 s
    assert table[-1, 0] == pytest.approx(12.0)
    np.testing.assert_allclose(table[[0, -1], 4:], 0.0, atol=1e-12)


def test_sweep_grid_on_two_workers(tmp_path, capsys):
    code, out, err = _run(
        [
            'sweep',
            '--n-amp',
            '30',
            '--n-phi',
            '20',
            '--workers',
            '2',
            '--amp-max',
            '2.0',
            '--out',
            str(tmp_path),
        ],
        capsys,
    )
    assert code == 0 and 'best feasible grid point' in out and '600/600' in err
    table = np.loadtxt(tmp_path / 'sweep.csv', delimiter=',', skiprows=1)
    assert table.shape == (600, 8)  # two chunks of gaits, one per worker
    direct = net_motion_three_link(Swimmer.paper_three_link(), table[:, 0], table[:, 1])
    np.testing.assert_allclose(table[:, 2], direct.X_over_L, atol=1e-12)
    assert (tmp_path / 'sweep.png').stat().st_size > 10_000


def test_optimize_json_reproduces_the_sanity_figure(capsys):
    code, out, _ = _run(['optimize', 'eps', '--phi', str(math.pi / 2), '--json'], capsys)
    result = json.loads(out)
    assert code == 0
    assert result['parameters']['eps'] == pytest.approx(1.65, abs=0.02)
    assert result['value'] == pytest.approx(0.079, abs=0.001)


def test_asymptotic_json(capsys):
    code, out, _ = _run(['asymptotic', '--phi', str(math.pi / 2), '--json'], capsys)
    result = json.loads(out)
    assert code == 0
    assert result['X2_over_L'] == pytest.approx(result['f1_over_L'], rel=1e-10)
    assert result['X4_over_L'] == pytest.approx(result['f2_over_L'], rel=1e-8)
    assert result['eps_opt_asymptotic']['eps'] == pytest.approx(
        math.sqrt(result['f1_over_L'] / (2 * abs(result['f2_over_L'])))
    )


def test_input_errors_exit_cleanly(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(['optimize', 'eps', '--delta', '1.5'])
    assert exit_info.value.code == 2
    assert 'delta' in capsys.readouterr().err


def test_reproduce_summary_has_exactly_the_issue_keys(tmp_path):
    summary = reproduce(tmp_path, grid_3link=10, grid_5link=8, workers=1)
    assert set(summary) == set(SUMMARY_KEYS)
    for section, keys in SUMMARY_KEYS.items():
        assert set(summary[section]) == keys
    values = []
    for section in summary.values():
        for item in section.values():
            values.extend(item.values() if isinstance(item, dict) else [item])
    assert all(type(v) is float and math.isfinite(v) for v in values)
    three = summary['three_link']
    assert three['eps_opt_at_phi_half_pi']['eps'] == pytest.approx(1.65, abs=0.02)
    assert three['eps_opt_at_phi_half_pi']['X_over_L'] == pytest.approx(0.079, abs=0.001)
    assert three['global_opt']['X_over_L'] >= three['eps_opt_at_phi_half_pi']['X_over_L']
    assert json.loads((tmp_path / 'summary.json').read_text()) == summary
    for name in ('x_vs_eps', 'x_vs_phi', 'x_vs_eta', 'map_3link', 'map_5link', 'turning_curvature'):
        assert (tmp_path / f'{name}.png').stat().st_size > 10_000
