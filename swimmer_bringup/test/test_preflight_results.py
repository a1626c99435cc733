"""The preflight's results file: what the preflight writes, the session runner reads back."""

import yaml

from swimmer_bringup.session.preflight_results import (
    CheckResult,
    first_failure,
    read_results,
    write_results,
)

RESULTS = [
    CheckResult('serial', True, '/dev/ttyUSB0 open, 15 frames sent', {'frames': 15}),
    CheckResult('natnet', False, 'Motive streams at 60.0 Hz', {'rate': 60.0, 'version': '4.1'}),
    CheckResult('joints', None, 'not checked: the mocap frame is wrong'),
]


def test_results_read_back_as_written_in_order(tmp_path):
    path = tmp_path / 'preflight.yaml'
    write_results(path, RESULTS)
    assert read_results(path) == RESULTS
    assert [p.name for p in tmp_path.iterdir()] == ['preflight.yaml']  # no temporary left
    document = yaml.safe_load(path.read_text())  # the format the recording's metadata holds
    assert document['preflight'][1] == {
        'check': 'natnet',
        'ok': False,
        'line': 'Motive streams at 60.0 Hz',
        'figures': {'rate': 60.0, 'version': '4.1'},
    }


def test_the_first_failed_check_skipped_ones_are_no_failure():
    assert first_failure(RESULTS) == RESULTS[1]
    assert first_failure([RESULTS[0], RESULTS[2]]) is None
    assert str(RESULTS[2]) == 'skip joints: not checked: the mocap frame is wrong'
    assert str(RESULTS[0]) == 'ok   serial: /dev/ttyUSB0 open, 15 frames sent'
