"""The main job: a simulated pool session, its recording, and its report.

    ros_ws/swimmer demo [--five-link] [--cycles N] [--set key.sub=value ...] [--sweep] [--check]

By default: the 3-link prototype in the simulated pool, the paper's run (eps = 0.78 rad,
phi = 0.25 rad) for 10 cycles, recorded to runs/<timestamp>/session.mcap, and the run
report in runs/<timestamp>/report/. --sweep runs a short phase sweep instead.
"""

import argparse
import sys
from datetime import datetime
from pathlib import Path

from ament_index_python.packages import get_package_share_directory

from swimmer_bringup.experiments.sweep import SweepPlan, run_sweep
from swimmer_bringup.session.description import prepare
from swimmer_bringup.session.runner import SessionFailure, SessionRunner
from swimmer_model.analysis.report import ReportError, read_recording, summary_text, write_report


def config_dir() -> Path:
    return Path(get_package_share_directory('swimmer_bringup')) / 'config'


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog='ros_ws/swimmer demo',
        description=__doc__.split('\n\n')[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument('--five-link', action='store_true', help='the 5-link travelling wave')
    parser.add_argument('--cycles', type=int, default=10, help='gait cycles (default 10)')
    parser.add_argument(
        '--set',
        action='append',
        default=[],
        metavar='KEY=VALUE',
        help='override the session, e.g. gait.phase=1.2',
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
    name = 'session_sim_5link.yaml' if args.five_link else 'session_sim_3link.yaml'
    run_dir = (args.runs / datetime.now().strftime('%Y%m%d-%H%M%S')).resolve()
    overrides = [*args.set, f'gait.cycles={args.cycles}']
    session = prepare(config_dir() / name, overrides, args.runs, '--runs', args.check)
    if isinstance(session, int):
        return session
    try:
        if args.sweep:
            plan = SweepPlan(
                session=config_dir() / name,
                overrides=args.set,
                cycles=2,
                start_deg=15.0 if not args.five_link else -90.0,
                stop_deg=165.0 if not args.five_link else -15.0,
                step_deg=30.0,
            )
            run_sweep(plan, run_dir)
            print(f'demo: sweep written to {run_dir}')
            return 0
        code = SessionRunner(session, run_dir, duration=None, echo=False).run()
        if code != 0:
            print(f'demo: the session failed; logs in {run_dir / "logs"}', file=sys.stderr)
            return code
        summary = write_report(read_recording(run_dir / 'session.mcap'), run_dir / 'report')
    except (SessionFailure, ReportError) as error:
        print(f'demo: {error}', file=sys.stderr)
        return 1
    print(summary_text(summary))
    print(f'demo: recording {run_dir / "session.mcap"}')
    print(f'demo: report    {run_dir / "report" / "index.html"}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
