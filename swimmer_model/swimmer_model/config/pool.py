"""The lab's pool: its inner size in the pool frame (the frame the mocap is calibrated to).

The pool frame is z-up with its origin at a corner of the water and x along the long side
(swimmer_model/doc/model.md); the mocap configuration describes that frame, so the pool's
size is part of it (`mocap.pool` in swimmer_bringup/config/mocap_*.yaml). The simulated
pool's walls and the run report's drawing of the pool both take it from here. Pure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class PoolGeometry:
    """Inner length along x and width along y [m] of the water, and its depth [m]."""

    length: float = 4.01
    width: float = 1.51
    water_depth: float = 0.06

    def __post_init__(self) -> None:
        for name in ('length', 'width', 'water_depth'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f'pool {name} must be a positive number of metres, got {value!r}')

    @property
    def centre(self) -> tuple[float, float]:
        """The middle of the water (x, y) [m]."""
        return (self.length / 2.0, self.width / 2.0)


LAB_POOL = PoolGeometry()
"""The paper's pool: 401 x 151 cm, water 6 cm deep."""
