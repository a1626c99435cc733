"""The main job: a simulated pool session, its recording, and its report.

    ros_ws/swimmer demo [--five-link] [--cycles N] [--pool perfect|lab] [--steer]
                        [--set key.sub=value ...] [--sweep] [--check]

By default: the 3-link prototype in the simulated pool, the paper's run (eps = 0.78 rad,
phi = 0.25 rad) for 10 cycles, recorded to runs/<timestamp>/session.mcap, and the run
report in runs/<timestamp>/report/. The live view (the session's `foxglove:` section) is on:
connect Foxglove to the ws:// URL printed at the start. --sweep runs a short phase sweep
instead. --pool lab runs it in the lab-like simulated pool (drag, walls, floating links,
imperfect servos and mocap: hardware.sim.preset=lab) instead of the model's own perfect one.
--steer closes the loop: the steering node swims the 3-link through two waypoints 0.2 m
apart and back to its start (STEER below; STEER_LAB with --pool lab), the gait ramping out
when it is there (at most STEER_CYCLES cycles, under 10 minutes); the report adds
steering.png, the course with the goal at each cycle.

SIGINT (Ctrl-C), SIGTERM and SIGHUP stop the session in order (the robot at neutral); the
report of what was recorded is still written, and the exit status is 128 + the signal
(130 for Ctrl-C), without a traceback.
"""

import argparse
import math
import signal
import sys
from dataclasses import replace
from pathlib import Path

from ament_index_python.packages import get_package_share_directory

from swimmer_bringup.experiments.session_options import (
    SessionOption,
    in_force,
    set_by,
    with_options,
)
from swimmer_bringup.experiments.sweep import SweepPlan, run_sweep
from swimmer_bringup.session.description import EXIT_CONFIG, prepare
from swimmer_bringup.session.run_folder import run_folder_name
from swimmer_bringup.session.runner import (
    SessionFailure,
    SessionRunner,
    install_stop_handlers,
    say,
)
from swimmer_model.analysis.report import write_report
from swimmer_model.analysis.report_text import summary_text
from swimmer_model.analysis.run import ReportError, read_recording
from swimmer_model.config.schema import ConfigError, Problem

VIEW_ON = 'foxglove.enabled=true'
CYCLES = 10  # the demo's gait cycles (--cycles)
SWEEP_CYCLES = 2  # cycles per point of --sweep, unless --cycles or --set gait.cycles
# The steered demo: a faster-travelling gait than the paper's run (eps 0.9, phi 1.2 rad at
# 0.75 Hz, 3.4 mm per cycle in the delta = 0.05 pool; reversals and offsets up to 0.29 rad
# within the 6 rad/s rate limit), two waypoints 0.2 m apart and back to the start: the pose
# at the first full-amplitude cycle boundary, about (2.0, 0.68) (the ramp in bends the body
# and moves the base link 7.5 cm sideways from where it was set down, (2.0, 0.755)).
# In the lab water that gait strides about 10 cm per cycle, past any 5 cm target: there the
# course is swum with eps 0.78, phi pi/2 at 0.5 Hz (6 cm per cycle), slowing to eps 0.4
# (1 cm per cycle) within three strides of a target (the steering's approach amplitude).
STEER_CYCLES = {'perfect': 420, 'lab': 280}  # caps: 9.3 minutes; it stops when it is back
STEER_COURSE = [
    'steering.enabled=true',
    'steering.goal={mode: waypoints, points: [[2.2, 0.72], [2.0, 0.7]], tolerance: 0.05, '
    'return_to_start: true}',
]
STEER = ['gait.amplitude=0.9', 'gait.phase=1.2', 'gait.frequency=0.75', *STEER_COURSE]
STEER_LAB = [
    'gait.amplitude=0.78',
    f'gait.phase={math.pi / 2}',
    'gait.frequency=0.5',
    'nodes.steering.approach_amplitude=0.4',
    *STEER_COURSE,
]


def config_dir() -> Path:
    return Path(get_package_share_directory('swimmer_bringup')) / 'config'


def session_options(args: argparse.Namespace) -> tuple[SessionOption, SessionOption]:
    """--pool and --cycles as session options, each with the value in force (a --set of
    its key wins over the option's default; ConfigError if it disagrees with the option
    given, or for --cycles under 1)."""
    if args.cycles is not None and args.cycles < 1:
        raise ConfigError(
            [
                Problem(
                    f'--cycles {args.cycles}',
                    None,
                    'session.gait.cycles',
                    'the demo runs a whole number of cycles (0 would never end)',
                    'an integer >= 1',
                )
            ]
        )
    pool = SessionOption('--pool', 'hardware.sim.preset', args.pool or 'perfect', bool(args.pool))
    pool = replace(pool, value=in_force(pool, args.set))
    default = STEER_CYCLES.get(pool.value, STEER_CYCLES['perfect']) if args.steer else CYCLES
    given = args.cycles is not None
    cycles = SessionOption('--cycles', 'gait.cycles', args.cycles if given else default, given)
    return pool, replace(cycles, value=in_force(cycles, args.set))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog='ros_ws/swimmer demo',
        description=__doc__.split('\n\n')[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument('--five-link', action='store_true', help='the 5-link travelling wave')
    parser.add_argument(
        '--cycles', type=int, help=f'gait cycles (default {CYCLES}; >= 1: 0 would never end)'
    )
    parser.add_argument(
        '--pool',
        choices=('perfect', 'lab'),
        help="the simulated pool's preset (default perfect: the model's own fluid)",
    )
    parser.add_argument(
        '--set',
        action='append',
        default=[],
        metavar='KEY=VALUE',
        help='override the session, e.g. gait.phase=1.2',
    )
    parser.add_argument(
        '--steer',
        action='store_true',
        help='steer the 3-link through waypoints and back to its start (the steering node)',
    )
    parser.add_argument(
        '--sweep',
        action='store_true',
        help='a short phase sweep (see python -m swimmer_bringup.experiments.sweep)',
    )
    parser.add_argument('--runs', type=Path, default=Path('runs'), help='parent directory')
    parser.add_argument(
        '--check',
        action='store_true',
        help='check the session the demo would run and print it; start nothing',
    )
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    if args.steer and args.five_link:
        parser.error('--steer steers the 3-link prototype (its harmonic gait)')
    try:
        pool, cycles = session_options(args)
    except ConfigError as error:
        print(error, file=sys.stderr)
        return EXIT_CONFIG
    name = 'session_sim_5link.yaml' if args.five_link else 'session_sim_3link.yaml'
    run_dir = (args.runs / run_folder_name('demo')).resolve()
    # The live view on (its URL printed as the session starts), unless --set turns it off.
    steer = (STEER_LAB if pool.value == 'lab' else STEER) if args.steer else []
    overrides = [VIEW_ON, *steer, *with_options(args.set, [pool, cycles])]
    session = prepare(config_dir() / name, overrides, args.runs, '--runs', args.check)
    if isinstance(session, int):
        return session
    runner = None
    try:
        if args.sweep:
            plan = SweepPlan(
                session=config_dir() / name,
                overrides=with_options(args.set, [pool]),
                cycles=cycles.value if cycles.given or set_by(args.set, cycles) else SWEEP_CYCLES,
                start_deg=15.0 if not args.five_link else -90.0,
                stop_deg=165.0 if not args.five_link else -15.0,
                step_deg=30.0,
            )
            run_sweep(plan, run_dir)
            say(f'demo: sweep written to {run_dir}')
            return 0
        runner = SessionRunner(session, run_dir, duration=None, echo=False)
        install_stop_handlers(runner)
        code = runner.run()
        if code != 0:
            say(f'demo: the session failed; logs in {run_dir / "logs"}', error=True)
            return code
        stopped = runner.stop_signal
        if stopped is not None:  # report what there is; a second signal ends the demo
            for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
                signal.signal(sig, signal.SIG_DFL)
            say(f'demo: stopped by {signal.Signals(stopped).name}: reporting what was recorded')
        summary = write_report(read_recording(run_dir / 'session.mcap'), run_dir / 'report')
    except (SessionFailure, ReportError) as error:
        say(f'demo: {error}', error=True)
        return 128 + runner.stop_signal if runner and runner.stop_signal else 1
    except OSError as error:  # the run folder failed while the report was written
        say(f'demo: {error.filename or run_dir}: {error.strerror or error}', error=True)
        return 1
    say(summary_text(summary))
    say(f'demo: recording {run_dir / "session.mcap"}')
    say(f'demo: report    {run_dir / "report" / "index.html"}')
    return 0 if stopped is None else 128 + stopped


if __name__ == '__main__':
    sys.exit(main())
