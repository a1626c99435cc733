"""Feedforward for steering: the motion per cycle as a function of the gait's offset.

The perfect-fluid model gives the net motion of one cycle, (X, Y, dbeta) in the body frame at
the cycle's start, for any gait. Offsetting every joint by gamma bends the mean shape into
a C and turns the swimmer (model.md: kappa L / gamma is a constant of the geometry at small
amplitude, and grows with it); reversing the phase reverses the motion. `CycleMap`
tabulates the motion over gamma for the robot's actual geometry and gait, in both
directions, and inverts it: the offset that turns by a wanted angle per cycle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from swimmer_model.gaits.families import (
    GaitError,
    three_link_parameters,
    travelling_wave_parameters,
)
from swimmer_model.gaits.modulated import HarmonicCoefficients
from swimmer_model.gaits.values import GaitSpec
from swimmer_model.physics.batch import net_motion_harmonic
from swimmer_model.physics.geometry import Swimmer

STEERABLE_FAMILIES = ('harmonic_3link', 'travelling_wave')
OFFSET_SAMPLES = 41  # table points over [-max_offset, max_offset]


@dataclass(frozen=True)
class SteeringCommand:
    """The steering controller's command for a cycle of a steerable gait: amplitude and phase
    [rad], offset gamma [rad] on every joint, direction +1 (the phase as given) or -1 (the
    phase reversed); the frequency and the ramps are the gait's, not the command's."""

    family: str
    n_joints: int
    amplitude: float
    phase: float
    offset: float = 0.0
    direction: int = 1

    @classmethod
    def of(cls, spec: GaitSpec, n_joints: int) -> SteeringCommand:
        """The gait's amplitude and phase, straight (offset 0) and forward: where the
        controller starts from; the offsets and directions are its own choice."""
        return cls(spec.family, n_joints, spec.amplitude, spec.phase)

    def params(self) -> HarmonicCoefficients:
        phase = self.phase * self.direction
        if self.family == 'harmonic_3link':
            amps, phases, _ = three_link_parameters(self.amplitude, phase)
        elif self.family == 'travelling_wave':
            amps, phases, _ = travelling_wave_parameters(self.n_joints, self.amplitude, phase)
        else:
            raise GaitError(f'steering needs one of {STEERABLE_FAMILIES}, got {self.family!r}')
        offsets = np.full(self.n_joints, self.offset)
        return HarmonicCoefficients(
            tuple(amps.tolist()), tuple(phases.tolist()), tuple(offsets.tolist())
        )


class CycleMap:
    """Motion per cycle (X, Y [m], dbeta [rad]) of a gait against its offset, both directions.

    max_offset [rad] bounds the offset (the joint limits minus the amplitude, say).
    """

    def __init__(self, swimmer: Swimmer, gait: SteeringCommand, max_offset: float) -> None:
        if not (math.isfinite(max_offset) and max_offset > 0.0):
            raise GaitError(f'max_offset must be positive, got {max_offset}')
        self.swimmer, self.gait, self.max_offset = swimmer, gait, float(max_offset)
        self.offsets = np.linspace(-self.max_offset, self.max_offset, OFFSET_SAMPLES)
        self._motion = {d: self._tabulate(d) for d in (1, -1)}

    def _tabulate(self, direction: int) -> np.ndarray:
        params = [
            SteeringCommand(**{**self.gait.__dict__, 'offset': g, 'direction': direction}).params()
            for g in self.offsets
        ]
        amps, phases, offsets = (np.array([p.arrays()[i] for p in params]) for i in range(3))
        motion = net_motion_harmonic(self.swimmer, amps, phases, offsets)
        length = motion.length
        return np.stack([motion.X * length, motion.Y * length, motion.dbeta], axis=-1)

    def motion(self, offset: float, direction: int = 1) -> np.ndarray:
        """(X, Y [m], dbeta [rad]) of one cycle at this offset, interpolated in the table."""
        table = self._motion[direction]
        g = float(np.clip(offset, -self.max_offset, self.max_offset))
        return np.array([np.interp(g, self.offsets, table[:, i]) for i in range(3)])

    def travel_angle(self, offset: float = 0.0, direction: int = 1) -> float:
        """Direction of the displacement in the body frame at the cycle's start [rad]."""
        x, y, _ = self.motion(offset, direction)
        return math.atan2(y, x)

    def turn_range(self, direction: int = 1) -> tuple[float, float]:
        """Smallest and largest dbeta per cycle the offsets reach [rad]."""
        dbeta = self._motion[direction][:, 2]
        return float(dbeta.min()), float(dbeta.max())

    def offset_for_turn(self, dbeta: float, direction: int = 1) -> float:
        """The offset [rad] whose cycle turns by dbeta [rad] (clipped to the reachable range)."""
        table = self._motion[direction][:, 2]
        order = np.argsort(table)
        return float(np.interp(dbeta, table[order], self.offsets[order]))

    def turning_radius(self, direction: int = 1) -> float:
        """Smallest radius of the path the offsets reach: |advance| / |dbeta| per cycle [m]."""
        table = self._motion[direction]
        turning = np.abs(table[:, 2]) > 1e-9
        return float(
            np.min(np.hypot(table[turning, 0], table[turning, 1]) / np.abs(table[turning, 2]))
        )
