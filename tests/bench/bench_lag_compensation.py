"""Benchmark: servo lag compensation from mocap-rate samples, on the simulated HS-5685MH.

The command path as the wire sees it: an 11 ms MULTI frame carries the command for its
transmit instant, the servo model (swimmer_driver.sim.servos) chases it, the mocap samples
the true angle at 100 Hz. The figure is the same-time rms error of the measured joint angle
against the intended gait, as a percentage of the amplitude, without and with the lead
estimated from the samples (three estimate-and-lead rounds of 4 cycles each).

    ros_ws/swimmer exec python tests/bench/bench_lag_compensation.py
"""

import argparse
import math

import numpy as np

from swimmer_driver.servo.multi import FRAME_PERIOD
from swimmer_driver.sim.servos import HS5685MH, ServoBank
from swimmer_model.control.cycle_map import SteeringCommand
from swimmer_model.control.lag import LagEstimator, harmonic_response, lead

MOCAP_RATE = 100.0  # [Hz]
CYCLES = 4  # per window
ROUNDS = 3


def run(command, intended, period: float, cycles: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Frame the command through a servo bank; mocap-rate (t, true angles, intended)."""
    clock = [0.0]
    bank = ServoBank(
        ('joint_1', 'joint_2'), HS5685MH, clock=lambda: clock[0], initial=intended(0.0)
    )
    end = cycles * period
    frames = np.arange(0.0, end, FRAME_PERIOD)
    for t in frames:
        clock[0] = t
        bank.command(command(t), t)
    t = np.arange(period, end - FRAME_PERIOD, 1.0 / MOCAP_RATE)  # skip the first cycle
    true = np.array([bank.angles(x) for x in t])
    return t, true, np.array([intended(x) for x in t])


def figures(frequency: float, amplitude: float) -> tuple[float, float, np.ndarray]:
    omega = 2.0 * math.pi * frequency
    period = 1.0 / frequency
    params = SteeringCommand('harmonic_3link', 2, amplitude, math.pi / 2).params()
    amps, phases, offsets = params.arrays()

    def gait(p):
        a, ph, off = p.arrays()
        return lambda t: off + a * np.cos(omega * t + ph)

    intended = gait(params)
    t, true, want = run(intended, intended, period, CYCLES + 1)
    before = 100.0 * np.sqrt(np.mean((true - want) ** 2)) / amplitude
    estimator = LagEstimator()
    command = params
    for _ in range(ROUNDS):
        # the response of the servos to what they were sent, folded into the estimate
        t, true, _ = run(gait(command), intended, period, CYCLES + 1)
        sent = np.array([gait(command)(x) for x in t])
        response = harmonic_response(t, sent, true, omega)
        estimate = estimator.update(response)
        command = lead(params, omega, estimate, (-1.2, -1.2), (1.2, 1.2), (6.0, 6.0))
    t, true, want = run(gait(command), intended, period, CYCLES + 1)
    after = 100.0 * np.sqrt(np.mean((true - want) ** 2)) / amplitude
    return before, after, estimator.lag


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--amplitude', type=float, default=0.78, help='eps [rad] (0.78)')
    args = parser.parse_args()
    for frequency in (0.25, 0.5):
        before, after, lag = figures(frequency, args.amplitude)
        print(
            f'{frequency:.2f} Hz, eps {args.amplitude:.2f}: same-time rms error '
            f'{before:.2f}% of the amplitude open loop, {after:.2f}% with the lead '
            f'(estimated lag {", ".join(f"{1e3 * x:.1f}" for x in lag)} ms)'
        )


if __name__ == '__main__':
    main()
