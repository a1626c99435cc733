"""The demo's and the sweep's options against `--set` of the same key: one precedence rule.

An explicit option and a `--set` that disagree are refused in one line (exit 2) naming the
`--set` the user gave; an option left at its default gives way to the `--set`; every `--set`
is validated whatever wins. The demo is run with --check (nothing starts); the sweep's
main with its run replaced by a stub that keeps the plan.
"""

import subprocess
import sys

import pytest
import yaml

from swimmer_bringup.experiments import sweep
from swimmer_bringup.experiments.session_options import (
    INVALID,
    UNDECIDED,
    SessionOption,
    decided,
    in_force,
    with_options,
)
from swimmer_model.config.schema import ConfigError

EXIT_CONFIG = 2
CYCLES = SessionOption('--cycles', 'gait.cycles', 10, given=False)


def demo(*args: str) -> subprocess.CompletedProcess:
    command = [sys.executable, '-m', 'swimmer_bringup.experiments.demo', '--check', *args]
    return subprocess.run(command, capture_output=True, text=True, timeout=60, check=False)


def demo_cycles(*args: str) -> int:
    result = demo(*args)
    assert result.returncode == 0, result.stderr
    return yaml.safe_load(result.stdout)['session']['gait']['cycles']


def refused(result: subprocess.CompletedProcess, *words: str) -> str:
    lines = result.stderr.strip().splitlines()
    assert result.returncode == EXIT_CONFIG, result.stderr
    assert len(lines) == 1 and 'Traceback' not in result.stderr, result.stderr
    assert all(word in lines[0] for word in words), lines[0]
    return lines[0]


def test_the_set_that_decides_a_key_itself_or_a_mapping_above_it():
    assert decided([], 'gait.cycles') == (UNDECIDED, '')
    assert decided(['gait.phase=1'], 'gait.cycles') == (UNDECIDED, '')
    assert decided(['gait.cycles=5'], 'gait.cycles') == (5, 'gait.cycles=5')
    assert decided(['gait.cycles=5', 'gait={cycles: 3}'], 'gait.cycles') == (3, 'gait={cycles: 3}')
    assert decided(['gait.cycles=5', 'gait={phase: 1}'], 'gait.cycles') == (UNDECIDED, '')
    assert decided(['gait=5'], 'gait.cycles') == (INVALID, 'gait=5')


def test_an_option_at_its_default_gives_way_to_a_set_and_a_given_one_must_agree():
    assert in_force(CYCLES, []) == 10
    assert in_force(CYCLES, ['gait.cycles=5']) == 5
    given = SessionOption('--cycles', 'gait.cycles', 3, given=True)
    assert in_force(given, ['gait.cycles=3']) == 3
    with pytest.raises(ConfigError) as error:
        in_force(given, ['gait={cycles: 5}'])
    assert str(error.value).startswith(
        '--cycles 3: session.gait.cycles: disagrees with --set gait='
    )
    assert with_options(['gait.cycles=5'], [CYCLES]) == ['gait.cycles=5']
    assert with_options(['gait={phase: 1}'], [CYCLES]) == ['gait={phase: 1}', 'gait.cycles=10']


def test_demo_set_cycles_wins_over_the_cycles_default():
    assert demo_cycles() == 10
    assert demo_cycles('--set', 'gait.cycles=5') == 5
    assert demo_cycles('--cycles', '4', '--set', 'gait.cycles=4') == 4


def test_demo_cycles_and_a_set_that_disagree_are_refused():
    line = refused(demo('--cycles', '3', '--set', 'gait.cycles=5'), '--set gait.cycles=5')
    assert line.startswith('--cycles 3: session.gait.cycles: disagrees')
    refused(demo('--pool', 'lab', '--set', 'hardware.sim.preset=perfect'), 'hardware.sim.preset')


def test_demo_validates_every_set_whatever_wins():
    refused(demo('--set', 'gait.cycles=2.5'), '--set gait.cycles=2.5', 'session.gait.cycles')
    line = refused(demo('--set', 'gait=5'), 'session.gait')
    assert line.startswith('--set gait=5:'), line  # the user's key, not a derived one


def test_demo_refuses_zero_cycles():
    refused(demo('--cycles', '0'), '--cycles 0', 'session.gait.cycles')


@pytest.fixture
def sweep_plan(monkeypatch, tmp_path):
    """sweep.main with its run replaced: the plan it would have run, or its exit status."""
    plans = []

    def run(plan, out, resume=False, progress=True):
        plans.append(plan)
        return {}

    monkeypatch.setattr(sweep, 'run_sweep', run)

    def main(*args: str):
        code = sweep.main(['--preset', 'paper-3link', '--out', str(tmp_path / 'out'), *args])
        return plans[-1] if code == 0 else code

    return main


def test_sweep_set_cycles_wins_over_the_cycles_default(sweep_plan):
    assert sweep_plan().cycles == 3
    assert sweep_plan('--set', 'gait.cycles=5').cycles == 5
    assert sweep_plan('--cycles', '4').cycles == 4


def test_sweep_refuses_a_disagreeing_set_and_validates_every_set(sweep_plan, capsys):
    cases = {
        ('--cycles', '4', '--set', 'gait.cycles=5'): '--cycles 4: session.gait.cycles',
        ('--set', 'gait.cycles=2.5'): '--set gait.cycles=2.5: session.gait.cycles',
        ('--set', 'gait=5'): '--set gait=5: session.gait',
        ('--set', 'gait.cycles=0'): '--set gait.cycles=0: session.gait.cycles',
        ('--set', 'gait.phase=1'): '--set gait.phase=1: session.gait.phase',
    }
    for args, start in cases.items():
        capsys.readouterr()
        assert sweep_plan(*args) == EXIT_CONFIG, args
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(start), (args, lines)
