"""Swimmer geometry: a chain of elliptic links, the base link and the added-mass factor.

A `Swimmer` is the body only (swimmer_model/doc/model.md "Bodies"); gaits are separate objects
(gaits.py). Lengths are in any consistent unit (metres for the prototypes, L = 1 for the paper's
3-link theory); every kinematic result scales with that unit and is reported as a
fraction of the total length L = 2 * sum(l_k).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

WATER_DENSITY = 1000.0
"""Density of links and fluid [kg/m^3]; it cancels out of every kinematic result."""

ROTATIONAL_ADDED_MASS_DIVISOR = 8.0
"""Lamb's rotational added inertia of an ellipse: rho*pi*(a^2 - b^2)^2 / 8."""


class GeometryError(ValueError):
    """A swimmer description that is not physically meaningful."""


@dataclass(frozen=True)
class Link:
    """One elliptic link: semi-axes a (along the link) and b, joint offset l >= a [length]."""

    a: float
    b: float
    l: float  # noqa: E741 -- the paper's name for the joint offset
    name: str = ''

    def __post_init__(self) -> None:
        for label, value in (('a', self.a), ('b', self.b), ('l', self.l)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise GeometryError(
                    f'link {self.name or "?"}: {label} must be a positive '
                    f'finite number, got {value!r}'
                )
        if self.l < self.a:
            raise GeometryError(
                f'link {self.name or "?"}: joint offset l = {self.l} is shorter '
                f'than the semi-axis a = {self.a} (need l >= a)'
            )

    @property
    def has_gap(self) -> bool:
        """True when the ellipse stops short of its joints (l > a)."""
        return self.l > self.a


@dataclass(frozen=True)
class Swimmer:
    """N elliptic links in a chain, the body-frame (base) link and the added-mass factor.

    Joint j (0-based) joins links j and j+1, theta_j = beta_{j+1} - beta_j.
    depths: per-link immersed depth [length] (the draft of a floating link), or None for the
    planar model's per-unit-depth inertia; it scales each link's mass and added mass, so with
    depths the inertia is the link's real one [mass] and external forces are real forces.
    added_mass_factors: per-link multipliers of delta (a link that floats lower carries more
    added mass), or None for 1 on every link. Neither changes a result when uniform.
    """

    links: tuple[Link, ...]
    base_link: int
    delta: float = 1.0
    density: float = WATER_DENSITY
    name: str = ''
    depths: tuple[float, ...] | None = None
    added_mass_factors: tuple[float, ...] | None = None
    _arrays: dict[str, np.ndarray] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, 'links', tuple(self.links))
        if len(self.links) < 2:
            raise GeometryError(f'a swimmer needs at least 2 links, got {len(self.links)}')
        if not all(isinstance(link, Link) for link in self.links):
            raise GeometryError('links must be Link instances')
        if not (
            isinstance(self.base_link, (int, np.integer)) and 0 <= self.base_link < len(self.links)
        ):
            raise GeometryError(
                f'base_link must be an index in [0, {len(self.links) - 1}], got {self.base_link!r}'
            )
        if not (isinstance(self.delta, (int, float)) and 0 < self.delta <= 1):
            raise GeometryError(f'added-mass factor delta must be in (0, 1], got {self.delta!r}')
        if not (
            isinstance(self.density, (int, float))
            and math.isfinite(self.density)
            and self.density > 0
        ):
            raise GeometryError(f'density must be positive and finite, got {self.density!r}')
        for label in ('depths', 'added_mass_factors'):
            values = getattr(self, label)
            if values is None:
                continue
            values = tuple(float(v) for v in values)
            object.__setattr__(self, label, values)
            if len(values) != len(self.links) or not all(
                math.isfinite(v) and v > 0 for v in values
            ):
                raise GeometryError(
                    f'{label} must be {len(self.links)} positive finite numbers, got {values!r}'
                )
        a = np.array([link.a for link in self.links])
        b = np.array([link.b for link in self.links])
        l_ = np.array([link.l for link in self.links])
        object.__setattr__(self, '_arrays', {'a': a, 'b': b, 'l': l_})
        self._arrays['inertia'] = self._link_inertia()
        for array in self._arrays.values():
            array.setflags(write=False)

    # ---- derived quantities -------------------------------------------------------------
    @property
    def n_links(self) -> int:
        return len(self.links)

    @property
    def n_joints(self) -> int:
        return len(self.links) - 1

    @property
    def a(self) -> np.ndarray:
        """Semi-axes along the links, shape (N,) [length]."""
        return self._arrays['a']

    @property
    def b(self) -> np.ndarray:
        """Transverse semi-axes, shape (N,) [length]."""
        return self._arrays['b']

    @property
    def l(self) -> np.ndarray:  # noqa: E743 -- the paper's name
        """Joint offsets, shape (N,) [length]."""
        return self._arrays['l']

    @property
    def length(self) -> float:
        """Total length L = 2 * sum(l_k) [length]."""
        return float(2.0 * self.l.sum())

    @property
    def links_have_gaps(self) -> bool:
        """True when every link stops short of its joints, so ellipse overlap is meaningful."""
        return all(link.has_gap for link in self.links)

    def link_inertia(self) -> np.ndarray:
        """Diagonal of M_k + delta*M'_k per link in its principal frame, shape (N, 3).

        Columns: along the major axis [mass], across it [mass], rotation [mass*length^2].
        """
        return self._arrays['inertia']

    def _link_inertia(self) -> np.ndarray:
        a, b, rho = self.a, self.b, self.density
        mass = rho * math.pi * a * b
        inertia = mass * (a**2 + b**2) / 4.0
        added = (
            self.delta
            * rho
            * math.pi
            * np.stack([b**2, a**2, (a**2 - b**2) ** 2 / ROTATIONAL_ADDED_MASS_DIVISOR], axis=1)
        )
        if self.added_mass_factors is not None:
            added = added * np.array(self.added_mass_factors)[:, None]
        total = np.stack([mass, mass, inertia], axis=1) + added
        if self.depths is not None:
            total = total * np.array(self.depths)[:, None]
        return total

    # ---- variants -----------------------------------------------------------------------
    def with_base_link(self, base_link: int) -> Swimmer:
        """The same body with another link as the body frame."""
        return replace(self, base_link=base_link)

    def with_delta(self, delta: float) -> Swimmer:
        """The same body with another added-mass factor."""
        return replace(self, delta=delta)

    def immersed(
        self,
        depths: tuple[float, ...] | None,
        added_mass_factors: tuple[float, ...] | None = None,
    ) -> Swimmer:
        """The same body with per-link immersed depths [length] and added-mass factors."""
        return replace(self, depths=depths, added_mass_factors=added_mass_factors)

    def with_density(self, density: float) -> Swimmer:
        """The same body in another (common) density of links and fluid [kg/m^3]."""
        return replace(self, density=density)

    # ---- the paper's cases --------------------------------------------------------------
    @classmethod
    def uniform(
        cls,
        n_links: int,
        a: float,
        b: float,
        l: float,  # noqa: E741
        delta: float = 1.0,
        base_link: int | None = None,
        name: str = '',
    ) -> Swimmer:
        """N identical links; the base is the middle link (the lower middle for even N)."""
        if not (isinstance(n_links, (int, np.integer)) and n_links >= 2):
            raise GeometryError(f'n_links must be an integer >= 2, got {n_links!r}')
        links = tuple(Link(a, b, l, name=f'link_{k + 1}') for k in range(n_links))
        base = (n_links - 1) // 2 if base_link is None else base_link
        return cls(links, base, delta=delta, name=name)

    @classmethod
    def three_link(
        cls, eta: float, alpha: float, delta: float = 1.0, length: float = 1.0
    ) -> Swimmer:
        """The paper's 3-link theory: a_k = l_k, b_k = alpha*a_k, eta = 2*l_middle / L.

        eta in (0, 1), alpha in (0, 1]; total length `length` (default L = 1).
        """
        if not (0.0 < eta < 1.0):
            raise GeometryError(f'length ratio eta must be in (0, 1), got {eta!r}')
        if not (0.0 < alpha <= 1.0):
            raise GeometryError(f'aspect ratio alpha = b/a must be in (0, 1], got {alpha!r}')
        if not (length > 0 and math.isfinite(length)):
            raise GeometryError(f'length must be positive, got {length!r}')
        middle = eta * length / 2.0
        outer = (1.0 - eta) * length / 4.0
        links = tuple(
            Link(s, alpha * s, s, name=f'link_{k + 1}')
            for k, s in enumerate((outer, middle, outer))
        )
        return cls(links, 1, delta=delta, name=f'three_link_eta{eta:.4g}_alpha{alpha:.4g}')

    @classmethod
    def paper_three_link(cls, delta: float = 1.0) -> Swimmer:
        """The paper's reference 3-link theory case: eta = 1/3, alpha = 0.5, L = 1."""
        return cls.three_link(1.0 / 3.0, 0.5, delta=delta)

    @classmethod
    def paper_five_link(cls, delta: float = 1.0) -> Swimmer:
        """The paper's 5-link theory case: a = 1, b = 0.5, l = 1.1 per link."""
        return cls.uniform(5, 1.0, 0.5, 1.1, delta=delta, name='paper_five_link')

    @classmethod
    def prototype_three_link(cls, delta: float = 0.05) -> Swimmer:
        """The 3-link prototype: a = 0.15 m, b = 0.07 m, l = 0.175 m per link."""
        return cls.uniform(3, 0.15, 0.07, 0.175, delta=delta, name='three_link_prototype')

    @classmethod
    def prototype_five_link(cls, delta: float = 0.05) -> Swimmer:
        """The 5-link prototype: a = 0.10 m, b = 0.07 m, l = 0.125 m per link."""
        return cls.uniform(5, 0.10, 0.07, 0.125, delta=delta, name='five_link_prototype')
