"""The lab's pool: its inner size in the pool frame (the frame the mocap is calibrated to).

The pool frame is z-up with its origin at a corner of the water and x along the long side
(swimmer_model/doc/model.md). The mocap configuration describes that frame, so the pool's size
is part of it (`mocap.pool` in swimmer_bringup/config/mocap_*.yaml, read by
swimmer_driver.mocap.mapping). The simulated pool's walls and the run report's drawing of the
pool both take it from there; `LAB_POOL` is the paper's pool, the default. Pure.
"""

from __future__ import annotations

from swimmer_model.config.schema import Strict, declared


class PoolGeometry(Strict):
    """mocap.pool: the water's inner length along x, width along y and depth [m]."""

    length: float = declared(4.01, 'm', 'inner length along the pool x axis', gt=0.0)
    width: float = declared(1.51, 'm', 'inner width along the pool y axis', gt=0.0)
    water_depth: float = declared(0.06, 'm', 'depth of the water', gt=0.0)

    @property
    def centre(self) -> tuple[float, float]:
        """The middle of the water (x, y) [m]."""
        return (self.length / 2.0, self.width / 2.0)


LAB_POOL = PoolGeometry()
"""The paper's pool: 401 x 151 cm, water 6 cm deep."""
