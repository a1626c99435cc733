"""The lines a node prints for its supervisor, as the session runner reads them back."""

from swimmer_model.supervisor_lines import (
    DROPPED,
    GAIT_STARTED,
    RECORDING,
    error_of,
    ready_line,
    status_line,
    status_of,
    status_printer,
    statuses,
)


def test_status_lines_read_back_per_process_and_event_in_order():
    lines = [
        'recorder: [INFO] recording /swimmer/state [x] (reliable, volatile)\n',  # a log line
        status_line('recorder', RECORDING, '/swimmer/state') + '\n',
        status_line('model', RECORDING, '/other') + '\n',  # another process's
        status_line('recorder', RECORDING, '/swimmer/servo_frames') + '\n',
        status_line('recorder', DROPPED, 3) + '\n',
    ]
    assert statuses('recorder', lines, RECORDING) == ['/swimmer/state', '/swimmer/servo_frames']
    assert statuses('recorder', lines, DROPPED) == ['3']
    assert statuses('recorder', lines, GAIT_STARTED) == []
    assert status_of('recorder', lines[0]) is None
    assert status_of('model', lines[2]) == (RECORDING, '/other')


def test_a_printed_status_is_one_flushed_line_on_stdout(capsys):
    status_printer('gait_generator')(GAIT_STARTED, 'run-1/harmonic_3link-1')
    out = capsys.readouterr().out
    assert out == 'gait_generator: status gait_started run-1/harmonic_3link-1\n'
    assert statuses('gait_generator', out.splitlines(), GAIT_STARTED) == ['run-1/harmonic_3link-1']
    # and it is no ready or error line
    assert ready_line('gait_generator') not in out and error_of('gait_generator', [out]) is None
