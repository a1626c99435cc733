"""Benchmark of the simulated pool's physics: the `lab` pool against real time, and the model
with drag over a 100 x 100 map.

Prints JSON:
- per prototype, the `lab` pool (drag, floating links, walls, imperfect servos commanded every
  11 ms, Motive with noise, occlusions and flips) stepped frame by frame at 360 Hz over
  `--seconds` of pool time: its CPU time per pool second (the CPU share one core gives it;
  below 1 keeps real time) and the mean cost of a frame;
- the 3-link 100 x 100 (eps, phi) map of the model with the lab's drag (from rest over
  2 cycles at 0.25 Hz, 100 Gauss steps per cycle; the second cycle's X), and its wall time.

Run: PYTHONPATH=swimmer_model:swimmer_driver python tests/bench/bench_pool.py [--seconds S]
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import time

import numpy as np

from swimmer_driver.servo.multi import FRAME_PERIOD
from swimmer_driver.sim.markers import MocapBody, MotiveSettings, MotiveView
from swimmer_driver.sim.pool import SimulatedPool
from swimmer_driver.sim.schema import SimConfig
from swimmer_driver.sim.servos import ServoBank
from swimmer_driver.sim.settings import pool_settings, servo_errors
from swimmer_model.config.pool_geometry import LAB_POOL
from swimmer_model.gaits.families import ThreeLinkHarmonic, TravellingWave, three_link_parameters
from swimmer_model.physics.dynamics import harmonic_motion
from swimmer_model.physics.geometry import Swimmer

MOCAP_RATE = 360.0  # [Hz]
GRID = 100


def _lab_pool(swimmer: Swimmer, gait, seconds: float) -> dict[str, float]:
    lab = SimConfig.model_validate({'preset': 'lab', 'mocap_rate': MOCAP_RATE})
    now = [0.0]
    names = [f'joint_{k + 1}' for k in range(swimmer.n_joints)]
    servos = ServoBank(names, errors=servo_errors(lab, swimmer.n_joints), clock=lambda: now[0])
    pool = SimulatedPool(
        swimmer,
        servos.angles,
        0.0,
        (*LAB_POOL.centre, 0.0),
        pool_settings(lab, swimmer, LAB_POOL),
        log=lambda line: None,
    )
    bodies = [MocapBody(k, f'link_{k + 1}', k + 1) for k in range(swimmer.n_links)]
    view = MotiveView(
        pool.swimmer,
        bodies,
        MOCAP_RATE,
        MotiveSettings(
            lab.marker_noise,
            lab.occlusion_rate,
            lab.occlusion_duration,
            'y',
            lab.flip_rate,
            lab.flip_duration,
        ),
    )
    frames = round(seconds * MOCAP_RATE)
    next_command = 0.0
    cpu, wall = time.process_time(), time.perf_counter()
    for frame in range(1, frames + 1):
        t = frame / MOCAP_RATE
        while next_command <= t:  # the driver's MULTI frames
            servos.command(gait.theta(next_command), next_command)
            next_command += FRAME_PERIOD
        now[0] = t
        view.observe(pool.advance(t).link_poses)
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    return {
        'pool_seconds': seconds,
        'cpu_seconds': round(cpu, 3),
        'cpu_share_of_one_core': round(cpu / seconds, 3),
        'frame_cost_ms': round(1e3 * cpu / frames, 3),
        'wall_seconds': round(wall, 3),
        'net_displacement_m': round(float(np.hypot(*(pool.state.pose[:2] - pool_start()))), 4),
        'wall_contacts': pool.contact_count,
    }


def pool_start() -> np.ndarray:
    return np.array(LAB_POOL.centre)


def _drag_map() -> dict[str, float]:
    lab = SimConfig.model_validate({'preset': 'lab'})
    swimmer = Swimmer.prototype_three_link()
    settings = pool_settings(lab, swimmer, LAB_POOL)
    immersed = swimmer.immersed(settings.depths, settings.added_mass_factors)
    eps, phi = np.meshgrid(
        np.linspace(math.pi / GRID, math.pi / 2, GRID),
        np.linspace(math.pi / GRID, math.pi, GRID),
        indexing='ij',
    )
    start, cpu = time.perf_counter(), time.process_time()
    nets = harmonic_motion(
        immersed, settings.resistance, *three_link_parameters(eps, phi), 0.25, cycles=2
    )
    elapsed, cpu = time.perf_counter() - start, time.process_time() - cpu
    x = nets[..., -1, 0]
    best = np.unravel_index(np.argmax(x), x.shape)
    return {
        'grid': f'{GRID} x {GRID}',
        'wall_seconds': round(elapsed, 3),
        'cpu_seconds': round(cpu, 3),
        'max_X_m': round(float(x[best]), 5),
        'at_eps_rad': round(float(eps[best]), 3),
        'at_phi_rad': round(float(phi[best]), 3),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=20.0, help='pool time per prototype')
    args = parser.parse_args()
    omega = 2.0 * math.pi * 0.25
    result = {
        'machine': platform.processor() or platform.machine(),
        'mocap_rate_hz': MOCAP_RATE,
        'lab_pool_3link': _lab_pool(
            Swimmer.prototype_three_link(), ThreeLinkHarmonic(0.78, 0.25, omega=omega), args.seconds
        ),
        'lab_pool_5link': _lab_pool(
            Swimmer.prototype_five_link(),
            TravellingWave(4, 0.48, -math.pi / 4, omega=omega),
            args.seconds,
        ),
        'drag_map_3link': _drag_map(),
    }
    print(json.dumps(result, indent=2))


if __name__ == '__main__':
    main()
