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

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from swimmer_driver.mocap.planar import UP_AXES
from swimmer_model.config.yaml_file import read_yaml


class MocapConfigError(ValueError):
    """A mocap mapping that cannot be used; the message names the file and the entry."""


@dataclass(frozen=True)
class RigidBodyEntry:
    """One link's rigid body: link index along the chain (0-based), name and/or id."""

    link: int
    name: str | None = None
    id: int | None = None

    def __str__(self) -> str:
        label = ' '.join(
            part
            for part in (self.name and repr(self.name), self.id is not None and f'id {self.id}')
            if part
        )
        return f'link {self.link} (rigid body {label})'


@dataclass(frozen=True)
class PoolWalls:
    """The pool's inner size in the pool frame [m]: walls at x = 0, length and y = 0, width."""

    length: float
    width: float


@dataclass(frozen=True)
class Resolution:
    """Streaming id -> link index, and what did not resolve cleanly (one line each)."""

    link_of_id: dict[int, int]
    warnings: tuple[str, ...] = ()


@dataclass(frozen=True)
class MocapMapping:
    """Rigid bodies of the links, in link order, the tracker frame's up axis, the pool."""

    up_axis: str
    entries: tuple[RigidBodyEntry, ...]
    pool: PoolWalls | None = None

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
        """Rigid body names in link order; MocapConfigError if an entry has only an id."""
        missing = [str(entry) for entry in self.entries if not entry.name]
        if missing:
            raise MocapConfigError(f'rigid bodies need names here: {", ".join(missing)}')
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
    """Read and validate a mocap mapping for a swimmer of n_links links."""
    path = Path(path)
    document, _ = read_yaml(path, MocapConfigError)
    try:
        return mapping_from_dict(document, n_links)
    except MocapConfigError as error:
        raise MocapConfigError(f'{path}: {error}') from None


def mapping_from_dict(document: Any, n_links: int) -> MocapMapping:
    """Validate the parsed YAML document of a mocap mapping."""
    mocap = document.get('mocap') if isinstance(document, Mapping) else None
    if not isinstance(mocap, Mapping):
        raise MocapConfigError('the top level must be a mapping with a "mocap" key')
    up_axis = mocap.get('up_axis', 'y')
    if up_axis not in UP_AXES:
        raise MocapConfigError(f'mocap.up_axis must be one of {UP_AXES}, got {up_axis!r}')
    items = mocap.get('rigid_bodies')
    if not isinstance(items, list):
        raise MocapConfigError('mocap.rigid_bodies must be a list')
    entries = [_entry(index, item, n_links) for index, item in enumerate(items)]
    for key in ('link', 'name', 'id'):
        values = [getattr(e, key) for e in entries if getattr(e, key) is not None]
        repeated = sorted({v for v in values if values.count(v) > 1}, key=str)
        if repeated:
            raise MocapConfigError(f'mocap.rigid_bodies: {key} {repeated[0]!r} appears twice')
    missing = sorted(set(range(n_links)) - {e.link for e in entries})
    if missing:
        raise MocapConfigError(
            f'mocap.rigid_bodies: no rigid body for link(s) {missing} of the {n_links}-link robot'
        )
    pool = _pool(mocap['pool']) if mocap.get('pool') is not None else None
    return MocapMapping(up_axis, tuple(sorted(entries, key=lambda e: e.link)), pool)


def _pool(item: Any) -> PoolWalls:
    if not isinstance(item, Mapping) or set(item) != {'length', 'width'}:
        raise MocapConfigError('mocap.pool must be a mapping of length and width [m]')
    sizes = {key: item[key] for key in ('length', 'width')}
    for key, value in sizes.items():
        if not (isinstance(value, (int, float)) and not isinstance(value, bool)) or not (
            math.isfinite(value) and value > 0
        ):
            raise MocapConfigError(f'mocap.pool.{key} must be a positive length [m], got {value!r}')
    return PoolWalls(float(sizes['length']), float(sizes['width']))


def _entry(index: int, item: Any, n_links: int) -> RigidBodyEntry:
    where = f'mocap.rigid_bodies[{index}]'
    if not isinstance(item, Mapping):
        raise MocapConfigError(f'{where}: expected a mapping with link and name and/or id')
    link, name, body_id = item.get('link'), item.get('name'), item.get('id')
    if not _is_int(link) or not 0 <= link < n_links:
        raise MocapConfigError(
            f'{where}: link must be an index in [0, {n_links - 1}], got {link!r}'
        )
    if name is not None and (not isinstance(name, str) or not name):
        raise MocapConfigError(f'{where}: name must be a non-empty string, got {name!r}')
    if body_id is not None and not _is_int(body_id):
        raise MocapConfigError(f'{where}: id must be an integer, got {body_id!r}')
    if name is None and body_id is None:
        raise MocapConfigError(f'{where}: needs a name or an id')
    return RigidBodyEntry(link, name, body_id)


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)
