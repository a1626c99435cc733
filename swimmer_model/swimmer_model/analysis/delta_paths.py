"""The perfect-fluid prediction along fixed shape paths for any delta: what a fit of delta
calls many times (analysis.fit.perfect_fluid). Pure numpy."""

from __future__ import annotations

import numpy as np

from swimmer_model.analysis.cycles import ShapePath, chained_poses, shape_columns
from swimmer_model.physics.connection import (
    locked_inertia,
    symmetric_inverse,
    velocity_from_inertia,
)
from swimmer_model.physics.geometry import Swimmer
from swimmer_model.physics.simulate import gauss_shapes, magnus_increments


class DeltaPaths:
    """The perfect-fluid prediction along fixed shape paths for any delta, at a fraction of
    the cost of predicted_nets (for fits that try many).

    The locked inertia M_bb and the shape momentum p are linear in the link inertias, which
    are linear in delta (body plus delta times the added mass): both are assembled once at
    two deltas, and each delta then costs one 3x3 cofactor solve per Gauss point, v = -M^-1 p.
    """

    ANCHORS = (0.5, 1.0)  # the two deltas assembled (any two distinct ones)

    def __init__(self, swimmer: Swimmer, paths: list[ShapePath]) -> None:
        self.paths = paths
        t0, t1, theta0, theta1, rate0, rate1 = shape_columns(paths)
        self.dt = t1 - t0
        shape, shape_rate = gauss_shapes(self.dt, theta0, theta1, rate0, rate1)
        terms = []
        for delta in self.ANCHORS:
            model = swimmer.with_delta(delta)
            locked = locked_inertia(model, shape)
            v = velocity_from_inertia(model, locked, shape_rate)
            m11, m12, m13, m22, m23, m33 = symmetric_inverse(*locked.inverse)
            p = -np.stack(
                [
                    m11 * v[0] + m12 * v[1] + m13 * v[2],
                    m12 * v[0] + m22 * v[1] + m23 * v[2],
                    m13 * v[0] + m23 * v[1] + m33 * v[2],
                ]
            )
            terms.append((np.stack([m11, m12, m13, m22, m23, m33]), p))
        (m_a, p_a), (m_b, p_b) = terms
        span = self.ANCHORS[1] - self.ANCHORS[0]
        self._m, self._dm = m_a, (m_b - m_a) / span
        self._p, self._dp = p_a, (p_b - p_a) / span

    def nets(self, delta: float) -> np.ndarray:
        """(dx, dy, dbeta) over each path at this delta, in the body frame at its start."""
        step = delta - self.ANCHORS[0]
        i11, i12, i13, i22, i23, i33 = symmetric_inverse(*(self._m + step * self._dm))
        p = self._p + step * self._dp
        v = -np.stack(
            [
                i11 * p[0] + i12 * p[1] + i13 * p[2],
                i12 * p[0] + i22 * p[1] + i23 * p[2],
                i13 * p[0] + i23 * p[1] + i33 * p[2],
            ]
        )
        steps = magnus_increments(v, self.dt)
        return np.array([poses[-1] for _, poses in chained_poses(self.paths, steps)]).reshape(-1, 3)
