"""Benchmark of the perfect-fluid engine: the 3-link 100 x 100 (eps, phi) map.

Prints JSON: the time of the whole map over (0, pi] x [0, pi] (spectral batch engine, one
process), its largest error against a tight DOP853 reference on a sample of the grid, and,
measured in the same run on a sample of the same gaits, the straightforward baseline
(solve_ivp RK45, rtol 1e-9, atol 1e-12, one gait at a time) with the speed ratio. Also the
cost of one online PoseIntegrator step (the model node's 100 Hz prediction).

Run: PYTHONPATH=swimmer_model python tests/bench/bench_model.py [--reference N] [--baseline N]
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import time

import numpy as np

from swimmer_model.gaits.families import ThreeLinkHarmonic
from swimmer_model.physics.batch import net_motion_three_link
from swimmer_model.physics.geometry import Swimmer
from swimmer_model.physics.simulate import PoseIntegrator, ode_net_motion

GRID = 100
REPEATS = 3
REFERENCE_RTOL, REFERENCE_ATOL = 1e-13, 1e-15
BASELINE_RTOL, BASELINE_ATOL = 1e-9, 1e-12
SEED = 20240601
STEP_SAMPLES = 2000
MOCAP_RATE = 100.0  # [Hz]


def _integrator_step_time() -> float:
    """Mean wall time [s] of PoseIntegrator.step on 100 Hz samples of a prototype gait."""
    swimmer = Swimmer.prototype_three_link()
    gait = ThreeLinkHarmonic(0.78, 0.25, omega=2 * math.pi * 0.5)
    t = np.arange(STEP_SAMPLES) / MOCAP_RATE
    theta, rate = gait.theta(t), gait.theta_dot(t)
    integrator = PoseIntegrator(swimmer)
    start = time.perf_counter()
    for k in range(STEP_SAMPLES):
        integrator.step(t[k], theta[k], rate[k])
    return (time.perf_counter() - start) / STEP_SAMPLES


def _sample(count: int, rng: np.random.Generator) -> np.ndarray:
    """Grid indices (i, j) to check: the corners of the hardest region plus random ones."""
    fixed = [(GRID - 1, GRID // 2), (GRID - 1, GRID - 1), (GRID // 2, GRID // 3)]
    rest = rng.choice(GRID * GRID, size=max(count - len(fixed), 0), replace=False)
    picks = fixed + [divmod(int(k), GRID) for k in rest]
    return np.array(picks[:count])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--reference', type=int, default=24, help='gaits checked vs DOP853')
    parser.add_argument('--baseline', type=int, default=8, help='gaits timed with RK45')
    args = parser.parse_args()
    swimmer = Swimmer.paper_three_link()
    eps = np.linspace(0.0, math.pi, GRID + 1)[1:]
    phi = np.linspace(0.0, math.pi, GRID)
    grid_eps, grid_phi = np.meshgrid(eps, phi, indexing='ij')

    times = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        motion = net_motion_three_link(swimmer, grid_eps, grid_phi)
        times.append(time.perf_counter() - start)

    rng = np.random.default_rng(SEED)
    errors = []
    for i, j in _sample(args.reference, rng):
        gait = ThreeLinkHarmonic(eps[i], phi[j])
        ref = ode_net_motion(swimmer, gait, 'DOP853', REFERENCE_RTOL, REFERENCE_ATOL)
        errors.append(
            max(abs(motion.X[i, j] - ref.X), abs(motion.Y[i, j] - ref.Y)) / swimmer.length
        )
        errors.append(abs(motion.dbeta[i, j] - ref.dbeta))

    baseline_times, baseline_errors = [], []
    for i, j in _sample(args.baseline, rng):
        gait = ThreeLinkHarmonic(eps[i], phi[j])
        start = time.perf_counter()
        base = ode_net_motion(swimmer, gait, 'RK45', BASELINE_RTOL, BASELINE_ATOL)
        baseline_times.append(time.perf_counter() - start)
        baseline_errors.append(abs(base.X - motion.X[i, j]) / swimmer.length)
    per_gait = float(np.mean(baseline_times))
    baseline_map = per_gait * GRID * GRID
    best = min(times)
    print(
        json.dumps(
            {
                'benchmark': '3-link perfect-fluid net-motion map',
                'machine': {'python': platform.python_version(), 'processor': platform.machine()},
                'swimmer': 'eta = 1/3, alpha = 0.5, delta = 1',
                'grid': {'eps': '(0, pi]', 'phi': '[0, pi]', 'points': GRID * GRID},
                'map_time_s': best,
                'map_times_s': times,
                'samples_per_period': {
                    'min': int(motion.samples.min()),
                    'max': int(motion.samples.max()),
                },
                'error_estimate_max_over_L': float(motion.error.max()),
                'reference': {
                    'method': 'DOP853',
                    'rtol': REFERENCE_RTOL,
                    'atol': REFERENCE_ATOL,
                    'gaits': args.reference,
                },
                'max_error_over_L': float(max(errors)),
                'baseline': {
                    'method': 'RK45',
                    'rtol': BASELINE_RTOL,
                    'atol': BASELINE_ATOL,
                    'gaits': args.baseline,
                    'time_per_gait_s': per_gait,
                    'extrapolated_map_time_s': baseline_map,
                    'max_deviation_over_L': float(max(baseline_errors)),
                },
                'speed_ratio': baseline_map / best,
                'pose_integrator_step_us': 1e6 * _integrator_step_time(),
            },
            indent=2,
        )
    )


if __name__ == '__main__':
    main()
