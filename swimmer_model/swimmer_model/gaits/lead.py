"""A gait led to cancel the servos' response: the command whose servo output is the gait.

A servo answers a harmonic command, to first order, with ratio * command(t - lag) (the
response control.lag estimates from the mocap). Commanding each joint j with
center_j + (gait_j(t + lag_j) - center_j) / ratio_j, its oscillation about its offset
advanced by the lag and divided by the ratio, makes the servo's output the gait itself.
Times are the gait's own (the schedule's unit angular frequency: lags become shifts of
2 pi f lag).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from swimmer_model.gaits.families import Gait


class LedGait(Gait):
    """gait with each joint's time shifted ahead by shift_j and its swing about center_j
    multiplied by gain_j."""

    def __init__(self, gait: Gait, shift: ArrayLike, gain: ArrayLike, center: ArrayLike) -> None:
        self.gait = gait
        self.shift, self.gain, self.center = (
            np.broadcast_to(np.asarray(v, dtype=float), (gait.n_joints,))
            for v in (shift, gain, center)
        )
        self.n_joints, self.period = gait.n_joints, gait.period

    @property
    def is_periodic(self) -> bool:
        return self.gait.is_periodic

    def _each(self, values, t: ArrayLike) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        return np.stack([values(t + self.shift[j])[..., j] for j in range(self.n_joints)], axis=-1)

    def theta(self, t: ArrayLike) -> np.ndarray:
        return self.center + self.gain * (self._each(self.gait.theta, t) - self.center)

    def theta_dot(self, t: ArrayLike) -> np.ndarray:
        return self.gain * self._each(self.gait.theta_dot, t)


def centers(gait: Gait) -> np.ndarray:
    """The joints' offsets, about which a lead scales the swing: a harmonic gait's own, or
    the ramped one's, else straight."""
    inner = getattr(gait, 'gait', gait)
    return np.asarray(getattr(inner, 'offsets', np.zeros(gait.n_joints)), dtype=float)
