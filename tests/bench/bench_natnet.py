#!/usr/bin/env python3
"""NatNet codec throughput: frames/s decoded (and encoded) for a 5-link swimmer's frame, and
decoded then checked (mocap.frame_check: every wire value, the sequence) as the bridge does.

Prints JSON. Two payloads per version: the five rigid bodies alone, and the same with what
Motive streams by default besides (three labeled markers per body, a marker set per body and
Motive's 'all' set).

    python tests/bench/bench_natnet.py [--seconds 1.0]
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path

# Benchmark the working tree's code, installed or not.
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / 'swimmer_driver'))

from swimmer_driver.mocap.frame_check import FrameCheck  # noqa: E402
from swimmer_driver.natnet import (  # noqa: E402
    Frame,
    LabeledMarker,
    MarkerSet,
    RigidBody,
    Version,
    decode_packet,
    encode_packet,
)

LINKS = 5
MARKERS_PER_LINK = 3
TARGET_FRAMES_PER_S = 5000.0
VERSIONS = (Version(3, 1), Version(4, 1), Version(4, 2))


def swimmer_frame(with_markers: bool) -> Frame:
    bodies = tuple(
        RigidBody(k, (0.1 * k, 0.03, -0.2 * k), (0.0, 0.382, 0.0, 0.924), 2e-4)
        for k in range(1, LINKS + 1)
    )
    if not with_markers:
        return Frame(123456, rigid_bodies=bodies, timestamp=1234.5)
    markers = tuple(
        LabeledMarker((k << 16) | m, (0.1 * k + 0.01 * m, 0.03, -0.2 * k), 0.014, 0x0A, 1e-4)
        for k in range(1, LINKS + 1)
        for m in range(1, MARKERS_PER_LINK + 1)
    )
    sets = tuple(
        MarkerSet(f'link{k}', tuple(m.position for m in markers if m.model_id == k))
        for k in range(1, LINKS + 1)
    )
    return Frame(
        123456,
        rigid_bodies=bodies,
        labeled_markers=markers,
        marker_sets=sets + (MarkerSet('all', tuple(m.position for m in markers)),),
        timestamp=1234.5,
    )


STREAM_FRAMES = 20_000  # consecutive frames the decode-and-check loop cycles through


def checked_stream(frame: Frame, version: Version) -> Callable[[], str]:
    """Decode and check, as the bridge's input does, the next packet of a stream of
    consecutive frames (at 360 Hz) on each call."""
    packets = itertools.cycle(
        [
            encode_packet(dataclasses.replace(frame, frame_number=n, timestamp=n / 360.0), version)
            for n in range(STREAM_FRAMES)
        ]
    )
    check = FrameCheck()
    return lambda: check.check(decode_packet(next(packets), version))


def rate(operation: Callable[[], object], seconds: float) -> float:
    """Calls per second: the best of five runs of about seconds/5 each."""
    calls = 100
    while True:  # size a run to about seconds / 5
        started = time.perf_counter()
        for _ in range(calls):
            operation()
        elapsed = time.perf_counter() - started
        if elapsed > seconds / 50:
            break
        calls *= 4
    calls = max(1, int(calls * (seconds / 5) / elapsed))
    best = float('inf')
    for _ in range(5):
        started = time.perf_counter()
        for _ in range(calls):
            operation()
        best = min(best, time.perf_counter() - started)
    return calls / best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=1.0, help='time per measurement')
    seconds = parser.parse_args().seconds
    results = []
    for version in VERSIONS:
        for with_markers in (False, True):
            frame = swimmer_frame(with_markers)
            packet = encode_packet(frame, version)
            assert len(decode_packet(packet, version).rigid_bodies) == LINKS
            results.append(
                {
                    'natnet_version': f'{version.major}.{version.minor}',
                    'content': f'{LINKS} rigid bodies'
                    + (
                        f', {LINKS * MARKERS_PER_LINK} labeled markers, {LINKS + 1} marker sets'
                        if with_markers
                        else ''
                    ),
                    'packet_bytes': len(packet),
                    'decode_frames_per_s': round(
                        rate(lambda p=packet, v=version: decode_packet(p, v), seconds)
                    ),
                    'decode_and_check_frames_per_s': round(
                        rate(checked_stream(frame, version), seconds)
                    ),
                    'encode_frames_per_s': round(
                        rate(lambda f=frame, v=version: encode_packet(f, v), seconds)
                    ),
                }
            )
    print(
        json.dumps(
            {
                'benchmark': 'natnet_codec',
                'python': platform.python_version(),
                'machine': platform.machine(),
                'target_decode_frames_per_s': TARGET_FRAMES_PER_S,
                'meets_target': all(
                    r['decode_and_check_frames_per_s'] >= TARGET_FRAMES_PER_S for r in results
                ),
                'results': results,
            },
            indent=2,
        )
    )


if __name__ == '__main__':
    main()
