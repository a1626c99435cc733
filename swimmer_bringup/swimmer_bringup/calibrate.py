"""calibrate: fit the servo calibration from the joint angles the mocap measures.

    python -m swimmer_bringup.calibrate SESSION [--set key.sub=value ...] [--output FILE]

Moves each servo alone, slowly and within half its joint's limits, through a staircase of
channel values and a slow sine (`servo.calibration_fit`), measures every joint angle with
the mocap, and fits the servo's neutral, counts per radian with sign, deadband, backlash and
lag, with uncertainties. A channel that moves another joint than the file says is found
and written with the joint it moves. Writes a new calibration file beside the session's
(servos_3link.calibrated-YYYYmmdd-HHMMSS.yaml, or --output), never over an existing file,
prints the difference to the old one, and refuses (exit 1, no file) a fit whose residual is
too large or that no joint follows, or when the rig fails. The robot ends at neutral. Exit
2: a configuration error (the session or its files, one line per problem; an --output that
exists). No ROS.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from datetime import datetime
from pathlib import Path

import yaml

from swimmer_bringup.bringup.lab import Lab, open_lab, session_parser
from swimmer_bringup.bringup.rig_io import FrameStreamer, MocapMonitor, joint_angles
from swimmer_bringup.session.description import EXIT_CONFIG
from swimmer_driver.servo.calibration import (
    ROOT_KEY,
    Calibration,
    JointCalibration,
    calibration_from_mapping,
)
from swimmer_driver.servo.calibration_fit import (
    CalibrationPlan,
    FitRefused,
    ServoFit,
    ServoProfile,
    fit_servo,
)
from swimmer_driver.servo.serial_link import SerialLink
from swimmer_model.config.schema import ConfigError

NATNET_TIMEOUT = 3.0  # [s]
REST = 0.5  # [s] at neutral between servos
Log = Callable[[str], None]


def _print(line: str) -> None:
    print(line, flush=True)


def measure(lab: Lab, plan: CalibrationPlan, log: Log = _print) -> list[ServoFit]:
    """Move every servo through the plan and fit it; the robot ends at neutral.
    FitRefused for a fit that must not be used; OSError / TimeoutError for the rig."""
    calibration = lab.calibration
    neutral = calibration.neutral_channels()
    link = SerialLink(lab.endpoints.serial_port, report=lambda _: None)
    if not link.open():
        raise OSError(f'cannot open {link.url}: {link.last_error}')
    streamer = FrameStreamer(link, lab.frame_template())
    monitor = MocapMonitor(lab.endpoints.natnet, lab.mapping, lab.robot.swimmer.n_links)
    fits = []
    try:
        monitor.connect(NATNET_TIMEOUT)
        monitor.start()
        streamer.start()
        time.sleep(REST)
        for joint in calibration.joints:
            profile = ServoProfile(plan, joint)
            log(f'calibrate: channel {joint.channel} ({joint.name}): {profile.duration:.0f} s')

            def channels(t: float, joint: JointCalibration = joint, p: ServoProfile = profile):
                values = list(neutral)
                values[joint.channel] = int(round(p(t)))
                return values

            origin = streamer.play(channels, profile.duration)
            streamer.hold(neutral)
            time.sleep(REST)
            times, angles = joint_angles(monitor.since(origin))
            sent = streamer.channel_history(joint.channel, origin)
            fits.append(fit_servo(profile, joint.channel, origin, sent, times, angles))
    finally:
        if streamer.running:
            streamer.hold(neutral)
            time.sleep(REST)
        streamer.stop()
        link.close()
        monitor.stop()
    moved = [fit.joint for fit in fits]
    for fit in fits:
        if moved.count(fit.joint) > 1:
            raise FitRefused(
                f'channels {[f.channel for f in fits if f.joint == fit.joint]} all move '
                f'{calibration.names[fit.joint]}: check the wiring'
            )
    return fits


def fitted_calibration(document: dict, source: str) -> Calibration:
    """The new file's `document` as the servo driver will read it: checked by the servo
    file's schema; FitRefused if the fit made it unusable."""
    try:
        return calibration_from_mapping(document, source)
    except ConfigError as error:
        raise FitRefused(f'the fitted calibration is unusable: {error.problems[0]}') from None


def difference(old: Calibration, new: Calibration, fits: Sequence[ServoFit]) -> list[str]:
    """One line per joint: what changed, in counts and in radians."""
    lines = []
    by_joint = {fit.joint: fit for fit in fits}
    for index, (a, b) in enumerate(zip(old.joints, new.joints, strict=True)):
        fit = by_joint[index]
        shift = (b.neutral - a.neutral) / abs(b.counts_per_rad)
        scale = abs(b.counts_per_rad) / abs(a.counts_per_rad) - 1
        parts = [
            f'{a.name}:',
            f'channel {a.channel}'
            + (f' -> {b.channel} (WIRING)' if a.channel != b.channel else ''),
            f'neutral {a.neutral} -> {b.neutral} +/- {fit.neutral_sd:.1f} ({shift:+.4f} rad)',
            f'counts_per_rad {a.counts_per_rad:g} -> {b.counts_per_rad:g} '
            f'+/- {fit.counts_per_rad_sd:.1f} ({scale:+.2%})',
        ]
        if (a.counts_per_rad > 0) != (b.counts_per_rad > 0):
            parts.append('SIGN FLIPPED')
        parts.append(
            f'backlash {b.backlash:.4f} +/- {fit.backlash_sd:.4f} rad, deadband '
            f'{b.deadband:.4f} rad, lag {b.lag:.3f} +/- {fit.lag_sd:.3f} s, residual '
            f'{fit.residual:.4f} rad'
        )
        lines.append(' '.join(parts[:3]) + ', ' + ', '.join(parts[3:]))
    return lines


def calibration_document(old: Calibration, fits: Sequence[ServoFit], old_path: Path) -> dict:
    """The new calibration file: the old one with each joint's fitted channel, neutral,
    scale and measures, and the fit's uncertainties (null where the run gave none)."""
    by_joint = {fit.joint: fit for fit in fits}
    joints, uncertainty = [], {}
    for index, joint in enumerate(old.joints):
        fit = by_joint.get(index)
        if fit is None:
            raise FitRefused(f'no channel moves {joint.name}: check its servo and wiring')
        joints.append(
            {
                **joint.model_dump(),
                'channel': fit.channel,
                'neutral': int(round(fit.neutral)),
                'counts_per_rad': round(float(fit.counts_per_rad), 2),
                'backlash': _measure(fit.backlash, 5),
                'deadband': _measure(fit.deadband, 5),
                'lag': _measure(fit.lag, 4),
            }
        )
        uncertainty[joint.name] = {
            key: _finite(getattr(fit, attr))
            for key, attr in (
                ('neutral', 'neutral_sd'),
                ('counts_per_rad', 'counts_per_rad_sd'),
                ('backlash', 'backlash_sd'),
                ('deadband', 'deadband_sd'),
                ('lag', 'lag_sd'),
                ('residual', 'residual'),
            )
        }
    section = {'servo': old.servo} if old.servo else {}
    section.update(
        bandwidth=old.bandwidth,
        joints=joints,
        fit={
            'previous': str(old_path),
            'date': datetime.now().isoformat(timespec='seconds'),
            'uncertainty': uncertainty,
        },
    )
    return {ROOT_KEY: section}


def _measure(value: float, digits: int) -> float:
    """A measured backlash, deadband [rad] or lag [s] for the file: 0 where the run could
    not tell (not finite) or the fit came out negative."""
    return round(max(float(value), 0.0), digits) if math.isfinite(value) else 0.0


def _finite(value: float) -> float | None:
    """An uncertainty for the file: rounded, None (null) where the run could not estimate
    it."""
    return round(float(value), 5) if math.isfinite(value) else None


def write_new(path: Path, document: dict) -> None:
    """Write `path` whole and only if it does not exist (FileExistsError otherwise)."""
    temporary = path.with_name(f'.{path.name}.{os.getpid()}.tmp')
    temporary.write_text(yaml.safe_dump(document, sort_keys=False))
    try:
        os.link(temporary, path)  # fails if path exists: never overwrite
    finally:
        temporary.unlink()


def default_output(servos: Path) -> Path:
    stamp = datetime.now().strftime('%Y%m%d-%H%M%S')
    return servos.with_name(f'{servos.stem}.calibrated-{stamp}{servos.suffix}')


def main(argv: Sequence[str] | None = None) -> int:
    parser = session_parser('calibrate', __doc__)
    parser.add_argument('--output', type=Path, help='the new calibration file (must not exist)')
    parser.add_argument('--hold', type=float, help='seconds per staircase level')
    parser.add_argument('--steps', type=int, help='staircase levels per side')
    parser.add_argument('--sine-period', type=float, help='seconds per sine cycle')
    parser.add_argument('--max-residual', type=float, help='largest staircase RMS [rad]')
    args = parser.parse_args(argv)
    options = {
        key: value
        for key, value in (
            ('hold', args.hold),
            ('steps', args.steps),
            ('sine_period', args.sine_period),
            ('max_residual', args.max_residual),
        )
        if value is not None
    }
    try:
        plan = CalibrationPlan(**options)
    except ValueError as error:
        parser.error(str(error))
    try:
        with open_lab(args.session, args.set) as lab:
            output = args.output or default_output(lab.session.servos)
            if output.exists():
                print(f'calibrate: {output} exists; never overwritten', file=sys.stderr)
                return EXIT_CONFIG
            fits = measure(lab, plan)
            document = calibration_document(lab.calibration, fits, lab.session.servos)
            new = fitted_calibration(document, str(output))
    except ConfigError as error:
        print(error, file=sys.stderr)
        return EXIT_CONFIG
    except FitRefused as error:
        print(f'calibrate: REFUSED: {error}', file=sys.stderr, flush=True)
        return 1
    except (OSError, TimeoutError) as error:
        print(f'calibrate: {error}', file=sys.stderr, flush=True)
        return 1
    for line in difference(lab.calibration, new, fits):
        print(f'calibrate: {line}', flush=True)
    try:
        write_new(output, document)
    except FileExistsError:
        print(f'calibrate: {output} appeared meanwhile; not overwritten', file=sys.stderr)
        return 1
    print(f'calibrate: wrote {output} (the old {lab.session.servos.name} is unchanged)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
