"""The measured and the predicted swimmer drawn as link ellipses, as plain values.

Each link is an ellipse of its semi-axes (a, b) at its pose in the pool frame: the shape
(measured joint angles) placed on the measured body pose and, where the prediction holds,
on the predicted one. A viewer's marker is one of these. Pure Python.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swimmer_model.analysis.live_prediction import Prediction
from swimmer_model.physics import se2
from swimmer_model.physics.geometry import Swimmer
from swimmer_model.physics.kinematics import link_poses

MEASURED_RGBA = (0.1, 0.7, 0.2, 0.8)
PREDICTED_RGBA = (1.0, 0.5, 0.0, 0.6)


@dataclass(frozen=True)
class Ellipse:
    """One link's outline: its pose in the pool frame [m, m, rad], semi-axes [m], colour."""

    ns: str  # 'measured' or 'predicted'
    index: int  # the link
    x: float
    y: float
    yaw: float
    a: float
    b: float
    rgba: tuple[float, float, float, float]


def outlines(swimmer: Swimmer, prediction: Prediction, theta: np.ndarray) -> list[Ellipse]:
    """The links at joint angles theta on the measured body pose and, if it holds, on the
    predicted one."""
    local = link_poses(swimmer, np.asarray(theta, dtype=float))  # (N, 3), base link frame
    shown = [('measured', prediction.measured, MEASURED_RGBA)]
    if prediction.predicted_valid:
        shown.append(('predicted', prediction.predicted, PREDICTED_RGBA))
    return [
        Ellipse(ns, k, float(x), float(y), float(yaw), link.a, link.b, rgba)
        for ns, base, rgba in shown
        for k, ((x, y, yaw), link) in enumerate(
            zip(se2.compose(base, local), swimmer.links, strict=True)
        )
    ]
