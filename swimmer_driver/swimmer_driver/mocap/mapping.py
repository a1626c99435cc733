"""The mocap mapping file: which tracked rigid body is which link, and the tracker's up axis.

swimmer_bringup/config/mocap_*.yaml:

    mocap:
      pool: {length: 4.01, width: 1.51}  # optional: the pool frame's walls [m]
      up_axis: y                     # y (Motive's default) or z
      rigid_bodies:                  # one entry per link, by name, by id, or both
        - {link: 0, name: link_1, id: 1}

The pool frame is the tracker's ground plane turned z-up: origin at a corner of the water, x
along the long side, so the walls are x = 0, x = length, y = 0 and y = width.

A rigid body is matched by name when the server defines that name (Motive's streaming ids
change when a body is re-created, names do not), otherwise by its configured id.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from pydantic import Field, ValidationInfo, model_validator

from swimmer_model.config.pool_geometry import LAB_POOL, PoolGeometry
from swimmer_model.config.schema import Strict, declared, refuse, validate
from swimmer_model.config.yaml_file import load_model


class RigidBodyEntry(Strict):
    """One link's rigid body: link index along the chain (0-based), name and/or id."""

    link: int = declared(description='0-based link index along the chain', ge=0)
    name: str | None = Field(None, min_length=1)
    id: int | None = declared(None, description='Motive streaming id', ge=0)

    @model_validator(mode='after')
    def _named(self) -> RigidBodyEntry:
        if self.name is None and self.id is None:
            raise refuse('name', 'neither a name nor an id', 'a name, an id or both')
        return self

    def __str__(self) -> str:
        label = ' '.join(
            part
            for part in (self.name and repr(self.name), self.id is not None and f'id {self.id}')
            if part
        )
        return f'link {self.link} (rigid body {label})'


class MocapSection(Strict):
    """mocap: the tracker's up axis, one rigid body per link, and the pool the frame is
    calibrated to (its size; default the paper's pool)."""

    up_axis: Literal['y', 'z'] = 'y'
    rigid_bodies: list[RigidBodyEntry] = Field(min_length=1)
    pool: PoolGeometry = Field(default_factory=PoolGeometry)

    @model_validator(mode='after')
    def _one_per_link(self, info: ValidationInfo) -> MocapSection:
        n_links = (info.context or {}).get('n_links')
        for index, entry in enumerate(self.rigid_bodies):
            if n_links is not None and entry.link >= n_links:
                raise refuse(
                    f'rigid_bodies.{index}.link',
                    f'{entry.link} is not a link of the {n_links}-link robot',
                    f'0..{n_links - 1}',
                )
        for key in ('link', 'name', 'id'):
            values = [getattr(e, key) for e in self.rigid_bodies if getattr(e, key) is not None]
            repeated = sorted({v for v in values if values.count(v) > 1}, key=str)
            if repeated:
                raise refuse(
                    'rigid_bodies', f'{key} {repeated[0]!r} appears twice', f'unique {key}s'
                )
        if n_links is not None:
            missing = sorted(set(range(n_links)) - {e.link for e in self.rigid_bodies})
            if missing:
                raise refuse(
                    'rigid_bodies',
                    f'no rigid body for link(s) {missing} of the {n_links}-link robot',
                    f'one entry per link 0..{n_links - 1}',
                )
        return self


class MocapFile(Strict):
    """A mocap mapping YAML file."""

    mocap: MocapSection


@dataclass(frozen=True)
class Resolution:
    """Streaming id -> link index, and what did not resolve cleanly (one line each)."""

    link_of_id: dict[int, int]
    warnings: tuple[str, ...] = ()


@dataclass(frozen=True)
class MocapMapping:
    """Rigid bodies of the links, in link order, the tracker frame's up axis and its pool."""

    up_axis: str
    entries: tuple[RigidBodyEntry, ...]
    pool: PoolGeometry = LAB_POOL

    def resolve(self, defined: Mapping[str, int] | None = None) -> Resolution:
        """Map streaming ids to links, given the server's rigid body names -> ids (None
        before any model definitions have arrived)."""
        link_of_id: dict[int, int] = {}
        warnings = []
        for entry in self.entries:
            body_id, problem = _resolve_entry(entry, defined)
            if problem:
                warnings.append(f'{entry}: {problem}')
            if body_id is None:
                continue
            if body_id in link_of_id:
                warnings.append(
                    f'{entry}: id {body_id} is already link {link_of_id[body_id]}; '
                    f'link {entry.link} stays untracked'
                )
                continue
            link_of_id[body_id] = entry.link
        return Resolution(link_of_id, tuple(warnings))

    def names(self) -> tuple[str, ...]:
        """Rigid body names in link order; ValueError if an entry has only an id."""
        missing = [str(entry) for entry in self.entries if not entry.name]
        if missing:
            raise ValueError(f'rigid bodies need names here: {", ".join(missing)}')
        return tuple(entry.name for entry in self.entries)


def _resolve_entry(
    entry: RigidBodyEntry, defined: Mapping[str, int] | None
) -> tuple[int | None, str]:
    """The entry's streaming id (None: unresolved) and a problem to report ('' for none)."""
    if entry.name and defined is not None and entry.name in defined:
        body_id = defined[entry.name]
        if entry.id is not None and entry.id != body_id:
            return body_id, (
                f'the server streams it as id {body_id}, not {entry.id}: using {body_id}'
            )
        return body_id, ''
    if entry.name and defined is not None:
        fallback = f'using id {entry.id}' if entry.id is not None else 'the link stays untracked'
        return entry.id, f'the server defines no rigid body of that name; {fallback}'
    if entry.id is None:
        return None, '' if defined is None else 'the link stays untracked'
    return entry.id, ''


def load_mocap(path: str | Path, n_links: int) -> MocapMapping:
    """Read and validate a mocap mapping for a swimmer of n_links links; ConfigError."""
    document, _ = load_model(
        path, MocapFile, what='a mocap mapping YAML file', context={'n_links': n_links}
    )
    return _mapping(document.mocap)


def mapping_from_dict(document: Any, n_links: int, source: str = '<memory>') -> MocapMapping:
    """Validate the parsed YAML document of a mocap mapping; ConfigError."""
    return _mapping(validate(MocapFile, document, source, context={'n_links': n_links}).mocap)


def _mapping(section: MocapSection) -> MocapMapping:
    entries = tuple(sorted(section.rigid_bodies, key=lambda e: e.link))
    return MocapMapping(section.up_axis, entries, section.pool)
