"""The preflight's checks on measured data: each returns ok, or one line saying what is wrong
and what to do. Pure: the measurements come from `rig_io` (or a test).

Lengths in metres, angles in radians, rates in hertz.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from swimmer_bringup.bringup.rig_io import MocapRecord
from swimmer_bringup.session.preflight_results import CheckResult
from swimmer_bringup.session.preflight_settings import PreflightSettings
from swimmer_driver.mocap.mapping import MocapMapping
from swimmer_driver.natnet.version import Version
from swimmer_driver.sim.pool import wall_contacts
from swimmer_model.config.pool_geometry import PoolGeometry
from swimmer_model.physics.geometry import Swimmer


def skipped(name: str, why: str) -> CheckResult:
    return CheckResult(name, None, f'not checked: {why}')


def check_serial(
    url: str, opened: bool, error: str | None, written: int, tried: int
) -> CheckResult:
    name = 'serial'
    if not opened:
        return CheckResult(
            name,
            False,
            f'cannot open {url}: {error}; plug in the MULTI module (USB) or set '
            'session.hardware.serial_port',
        )
    if written < tried:
        return CheckResult(
            name,
            False,
            f'{url}: only {written} of {tried} frames went out ({error}); check the cable and '
            'that no other program (a running servo_driver) holds the port',
        )
    return CheckResult(name, True, f'{url} open, {written} frames sent', {'frames': written})


def check_natnet(
    where: str,
    answered_version: str | None,
    error: str | None,
    frames: Sequence[tuple[int, float]],
    settings: PreflightSettings,
) -> CheckResult:
    """Motive's answer (its NatNet version, None: no answer) and the frame numbers and
    Motive times [s] of the frames received: the rate is Motive's own (frames the network
    lost do not lower it)."""
    name = 'natnet'
    if answered_version is None:
        return CheckResult(
            name,
            False,
            f'Motive at {where} did not answer ({error}); start Motive streaming '
            '(Data Streaming: Broadcast Frame Data) and check the address and '
            'session.hardware.natnet_command_port',
        )
    if Version.parse(answered_version) != Version.parse(settings.natnet_version):
        return CheckResult(
            name,
            False,
            f'Motive streams NatNet {answered_version}, expected {settings.natnet_version}; '
            'set the bitstream version in Motive (Data Streaming) or '
            'session.preflight.natnet_version',
        )
    numbers = np.array([f[0] for f in frames], dtype=float)
    times = np.array([f[1] for f in frames], dtype=float)
    if times.size < 3:
        return CheckResult(
            name, False, f'Motive answered but sent {times.size} frames; is it paused?'
        )
    span = times[-1] - times[0]
    rate = (numbers[-1] - numbers[0]) / span if span > 0 else math.inf
    received = times.size / (numbers[-1] - numbers[0] + 1)
    low = settings.mocap_rate * (1 - settings.rate_tolerance)
    high = settings.mocap_rate * (1 + settings.rate_tolerance)
    figures = {
        'version': answered_version,
        'rate': round(float(rate), 2),
        'received': round(float(received), 3),
    }
    if not low <= rate <= high:
        return CheckResult(
            name,
            False,
            f'Motive streams at {rate:.1f} Hz, expected {settings.mocap_rate:g} Hz; set the '
            'camera frame rate in Motive or session.preflight.mocap_rate',
            figures,
        )
    return CheckResult(
        name,
        True,
        f'NatNet {answered_version} at {rate:.1f} Hz, {received:.0%} of frames received',
        figures,
    )


def check_bodies(
    mapping: MocapMapping,
    mocap_file: str,
    defined: Mapping[str, int],
    records: Sequence[MocapRecord],
    settings: PreflightSettings,
) -> CheckResult:
    """Every rigid body of the mocap file defined, streamed, tracked, accurate."""
    name = 'rigid bodies'
    if not records:
        return CheckResult(name, False, 'no mocap frames to check')
    figures: dict[str, float | str] = {}
    for entry in mapping.entries:
        label = entry.name or f'id {entry.id}'
        if entry.name is not None and defined and entry.name not in defined:
            return CheckResult(
                name,
                False,
                f'rigid body {entry.name!r} (link {entry.link}) of {mocap_file} is not defined '
                f"in Motive (it has {sorted(defined)}); create it from that link's markers "
                'or fix the name in the mocap file',
            )
        bodies = [r.links[entry.link] for r in records]
        streamed = [b for b in bodies if b is not None]
        if not streamed:
            return CheckResult(
                name,
                False,
                f'rigid body {label} (link {entry.link}) is not streamed; enable it in '
                "Motive's Assets pane",
            )
        tracked = [b for b in streamed if b.tracked]
        fraction = len(tracked) / len(bodies)
        if fraction < settings.min_tracked:
            return CheckResult(
                name,
                False,
                f'rigid body {label} tracked in {fraction:.0%} of frames (need '
                f'{settings.min_tracked:.0%}); check that its markers are visible to the '
                'cameras',
            )
        error = float(np.mean([b.mean_error for b in tracked]))
        figures[f'{label}.mean_error'] = round(error, 6)
        if error > settings.max_marker_error:
            return CheckResult(
                name,
                False,
                f'rigid body {label}: mean marker error {error * 1e3:.2f} mm > '
                f'{settings.max_marker_error * 1e3:.2f} mm; recalibrate the cameras or '
                're-create the rigid body',
                figures,
            )
    return CheckResult(
        name, True, f'{len(mapping.entries)} rigid bodies tracked, marker error ok', figures
    )


def check_plane(
    records: Sequence[MocapRecord], up_axis: str, mocap_file: str, settings: PreflightSettings
) -> CheckResult:
    """The links lie flat in the water plane (pool z = 0) when read with the file's up axis."""
    name = 'up axis'
    bodies = [b for r in records for b in r.links if b is not None and b.tracked]
    if not bodies:
        return CheckResult(name, False, 'no tracked link to check')
    heights = np.array([b.position[2] for b in bodies])
    tilts = np.array([b.tilt for b in bodies])
    height = float(np.max(np.abs(heights)))
    tilt = float(np.max(tilts))
    figures = {'height': round(height, 4), 'tilt': round(tilt, 4)}
    fix = (
        f"Motive's up axis is not up_axis: {up_axis} of {mocap_file} (make them agree: "
        "Motive's Data Streaming > Up Axis), or its ground plane is not the water surface"
    )
    if height > settings.plane_tolerance:
        return CheckResult(
            name,
            False,
            f'links lie {height:.3f} m off the water plane (tolerance '
            f'{settings.plane_tolerance:g} m): {fix}',
            figures,
        )
    if tilt > settings.max_tilt:
        return CheckResult(
            name,
            False,
            f'links tilt {math.degrees(tilt):.1f} deg from flat: {fix}',
            figures,
        )
    return CheckResult(name, True, f'links flat in the water plane (up axis {up_axis})', figures)


def check_outline(
    swimmer: Swimmer, poses: np.ndarray | None, pool: PoolGeometry, settings: PreflightSettings
) -> CheckResult:
    """Every link's ellipse inside the pool (the mocap file's) with the margin, from mocap
    link poses (N, 3)."""
    name = 'outline'
    if poses is None:
        return CheckResult(name, False, 'no frame with every link tracked')
    length, width = pool.length, pool.width
    margin = settings.wall_margin
    shifted = poses - np.array([margin, margin, 0.0])
    contacts = wall_contacts(swimmer, shifted, length - 2 * margin, width - 2 * margin)
    if contacts:
        contact = contacts[0]
        link = [link.name for link in swimmer.links].index(contact.link)
        x, y, _ = poses[link]
        return CheckResult(
            name,
            False,
            f'{contact.link} at x = {x:.2f} m, y = {y:.2f} m is within {margin:g} m of the '
            f'{contact.wall} wall; move the swimmer towards the pool centre',
        )
    return CheckResult(name, True, f'inside the pool with {margin:g} m to spare')


@dataclass(frozen=True)
class JointStep:
    """One joint moved alone: commanded step [rad], and every joint's measured change."""

    joint: int
    commanded: float
    moved: np.ndarray


def check_joints(
    names: Sequence[str], steps: Sequence[JointStep], servos_file: str, settings: PreflightSettings
) -> CheckResult:
    """Each joint's step moved that joint by about the step, the right way, and no other."""
    name = 'joints'
    tolerance = settings.step_tolerance
    figures: dict[str, float | str] = {}
    for step in steps:
        own = float(step.moved[step.joint])
        joint = names[step.joint]
        figures[f'{joint}.moved'] = round(own, 4)
        others = [
            (i, float(m))
            for i, m in enumerate(step.moved)
            if i != step.joint and abs(m) > tolerance * abs(step.commanded)
        ]
        ratio = own / step.commanded
        if others and abs(own) < tolerance * abs(step.commanded):
            other, moved = max(others, key=lambda item: abs(item[1]))
            return CheckResult(
                name,
                False,
                f'commanding {joint} moved {names[other]} ({moved:+.3f} rad) and not {joint}: '
                f'servo channels swapped; fix the channels in {servos_file} or the wiring',
                figures,
            )
        if others:
            other, moved = others[0]
            return CheckResult(
                name,
                False,
                f'commanding {joint} also moved {names[other]} ({moved:+.3f} rad); check '
                'its linkage and the channels in ' + servos_file,
                figures,
            )
        if abs(ratio) < tolerance:
            return CheckResult(
                name,
                False,
                f'{joint} did not move ({own:+.3f} rad for {step.commanded:+.3f}); bind the '
                'receiver (swimmer_bringup.bind) and check the servo power',
                figures,
            )
        if ratio < 0:
            return CheckResult(
                name,
                False,
                f'{joint} moved {own:+.3f} rad for a {step.commanded:+.3f} rad step: its sign '
                f'is flipped; negate its counts_per_rad in {servos_file} or run '
                'swimmer_bringup.calibrate',
                figures,
            )
        if abs(ratio - 1) > tolerance:
            return CheckResult(
                name,
                False,
                f'{joint} moved {own:+.3f} rad for a {step.commanded:+.3f} rad step: its '
                f'counts_per_rad in {servos_file} is off; run swimmer_bringup.calibrate',
                figures,
            )
    return CheckResult(name, True, f'{len(steps)} joints each move alone, the right way', figures)
