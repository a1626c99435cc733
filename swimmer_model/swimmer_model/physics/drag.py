"""Hydrodynamic resistance the perfect fluid lacks: per-link resistive forces
(swimmer_model/doc/dynamics.md).

Each link k feels, in its own frame, a force against its velocity through the water
v_k = (u_k, w_k, omega_k) (tangential, normal, rotational), component by component:
    f_k = -(c1_k * v_k + c2_k * |v_k| * v_k),
the resistive-force form with a linear (viscous) and a quadratic (form drag) part and
separate tangential, normal and rotational coefficients. Its power f_k . v_k is never
positive: it only ever takes energy out of the swimmer.

`LinkResistance.from_geometry` estimates the coefficients of a floating elliptic link from
its semi-axes, its immersed depth d (draft) and drag coefficients from the literature:
- quadratic: 1/2 rho C_D A |v| v on the frontal area A (2a d normal, 2b d tangential), and
  the normal drag summed along the link for rotation, rho C_n d a^4 / 4;
- linear: the oscillatory (Stokes) boundary layer under the wetted bottom pi a b, shear
  rho sqrt(nu Omega / 2) v per unit area at the gait's angular frequency Omega, and its
  moment of area pi a b (a^2 + b^2) / 4 for rotation.
SI units throughout: coefficients per link (N, 3), linear [N s/m, N s/m, N m s], quadratic
[N s^2/m^2, N s^2/m^2, N m s^2].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from swimmer_model.physics.geometry import GeometryError, Swimmer

WATER_KINEMATIC_VISCOSITY = 1.0e-6
"""Kinematic viscosity of water near 20 C [m^2/s]."""
NORMAL_DRAG_COEFFICIENT = 1.6
"""Broadside drag of a 2:1 elliptic cylinder at Re 1e2..1e4 (Hoerner 1965, ch. 3)."""
TANGENTIAL_DRAG_COEFFICIENT = 0.6
"""Drag of a 2:1 elliptic cylinder along its major axis at laminar Re (White, Table 7.2)."""


@dataclass(frozen=True)
class DragCoefficients:
    """Dimensionless drag coefficients and the water's viscosity [m^2/s]; frequency [Hz] is
    where the Stokes layer's linear resistance is evaluated (the gait's frequency)."""

    normal: float = NORMAL_DRAG_COEFFICIENT
    tangential: float = TANGENTIAL_DRAG_COEFFICIENT
    viscosity: float = WATER_KINEMATIC_VISCOSITY
    frequency: float = 0.25

    def __post_init__(self) -> None:
        for name in ('normal', 'tangential', 'viscosity', 'frequency'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise GeometryError(f'drag {name} must be a finite number >= 0, got {value!r}')


@dataclass(frozen=True)
class LinkResistance:
    """Linear and quadratic resistance coefficients per link, arrays (N, 3) with columns
    tangential, normal, rotational (units in the module docstring)."""

    linear: np.ndarray
    quadratic: np.ndarray
    _nonzero: bool = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        linear = np.array(self.linear, dtype=float)
        quadratic = np.array(self.quadratic, dtype=float)
        if linear.ndim != 2 or linear.shape[1] != 3 or quadratic.shape != linear.shape:
            raise GeometryError(
                f'resistance coefficients must be two (N, 3) arrays, got {linear.shape} '
                f'and {quadratic.shape}'
            )
        if not (np.all(np.isfinite(linear)) and np.all(np.isfinite(quadratic))):
            raise GeometryError('resistance coefficients must be finite')
        if np.any(linear < 0) or np.any(quadratic < 0):
            raise GeometryError('resistance coefficients must be >= 0 (a drag never propels)')
        for array in (linear, quadratic):
            array.setflags(write=False)
        object.__setattr__(self, 'linear', linear)
        object.__setattr__(self, 'quadratic', quadratic)
        object.__setattr__(self, '_nonzero', bool(np.any(linear) or np.any(quadratic)))

    @property
    def n_links(self) -> int:
        return self.linear.shape[0]

    @property
    def nonzero(self) -> bool:
        """False when every coefficient is zero (the perfect fluid)."""
        return self._nonzero

    def forces(self, velocity: np.ndarray) -> np.ndarray:
        """Forces (3, N, ...) [N, N, N m] (tangential, normal, torque) on links moving with
        velocity (3, N, ...) through the water, each in its link's frame."""
        extra = (1,) * (velocity.ndim - 2)
        linear = self.linear.T.reshape(3, -1, *extra)
        quadratic = self.quadratic.T.reshape(3, -1, *extra)
        return -(linear + quadratic * np.abs(velocity)) * velocity

    def scaled(self, linear: float = 1.0, quadratic: float = 1.0) -> LinkResistance:
        """The same resistance with its linear and quadratic parts multiplied."""
        return LinkResistance(self.linear * linear, self.quadratic * quadratic)

    @classmethod
    def none(cls, n_links: int) -> LinkResistance:
        """No resistance: the perfect fluid."""
        return cls(np.zeros((n_links, 3)), np.zeros((n_links, 3)))

    @classmethod
    def proportional(cls, swimmer: Swimmer, rate: float) -> LinkResistance:
        """Linear resistance rate [1/s] times each link's own inertia (bodies plus added
        mass): a force -rate * (its momentum) on every link, so -rate times the whole
        momentum on the swimmer. Starting from rest it leaves the motion unchanged."""
        return cls(rate * swimmer.link_inertia(), np.zeros((swimmer.n_links, 3)))

    @classmethod
    def from_geometry(
        cls,
        swimmer: Swimmer,
        coefficients: DragCoefficients = DragCoefficients(),
        density: float = 1000.0,
    ) -> LinkResistance:
        """Coefficients of the swimmer's floating links from their semi-axes [m], immersed
        depths (swimmer.depths, required) [m], the drag coefficients and the water's
        density [kg/m^3]."""
        if swimmer.depths is None:
            raise GeometryError('drag from geometry needs the links immersed depths')
        a, b, d = swimmer.a, swimmer.b, np.array(swimmer.depths)
        omega = 2.0 * math.pi * coefficients.frequency
        shear = density * math.sqrt(coefficients.viscosity * omega / 2.0)  # [kg/(m^2 s)]
        bottom = math.pi * a * b
        linear = np.stack([shear * bottom, shear * bottom, shear * bottom * (a * a + b * b) / 4], 1)
        quadratic = np.stack(
            [
                0.5 * density * coefficients.tangential * 2.0 * b * d,
                0.5 * density * coefficients.normal * 2.0 * a * d,
                density * coefficients.normal * d * a**4 / 4.0,
            ],
            1,
        )
        return cls(linear, quadratic)


def drag_power(resistance: LinkResistance, velocity: ArrayLike) -> np.ndarray:
    """Power [W] the resistance does on links moving with velocity (3, N, ...): <= 0."""
    velocity = np.asarray(velocity, dtype=float)
    return (resistance.forces(velocity) * velocity).sum(axis=(0, 1))
