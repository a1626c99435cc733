"""Command-line options that set a session key, and the `--set` items of the same key.

One precedence rule for the demo and the sweep: an option given explicitly and a `--set` of
the same key (or of a mapping above it, e.g. `--set gait={cycles: 5}`) that disagree are
refused, naming the `--set` item as the user gave it; an option left at its default gives
way to the `--set`; and the option's value is added after the `--set` items only when none of
them decides the key, so no `--set` is ever overridden unseen and every one is validated with
the session. Pure Python.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from swimmer_model.config.schema import ConfigError, Problem
from swimmer_model.config.yaml_file import apply_overrides, parse_override

UNDECIDED = object()  # no --set decides the key
INVALID = object()  # a --set replaces a mapping above the key with something else


@dataclass(frozen=True)
class SessionOption:
    """An option of a command that sets a session key: its flag, the key (relative to
    session:), its value in force and whether the user gave it."""

    flag: str
    key: str
    value: Any
    given: bool

    def override(self) -> str:
        return f'{self.key}={self.value}'


def decided(overrides: list[str], key: str) -> tuple[Any, str]:
    """The value the `--set` items give `key` and the last item that decides it:
    (UNDECIDED, '') when none does, (INVALID, item) when one puts a non-mapping above it.
    ConfigError for a malformed item (naming it)."""
    parts = tuple(key.split('.'))
    document: dict[str, Any] = {}
    apply_overrides(document, (), overrides)
    deciding = [i for i in overrides if _above(parse_override(i)[0], parts)]
    node: Any = document
    for part in parts:
        if not isinstance(node, dict):
            return INVALID, deciding[-1]
        if part not in node:
            return UNDECIDED, ''
        node = node[part]
    return node, deciding[-1]


def _above(keys: tuple[str, ...], parts: tuple[str, ...]) -> bool:
    """Whether an item setting `keys` sets the key `parts` (itself or a mapping above it)."""
    return parts[: len(keys)] == keys


def in_force(option: SessionOption, overrides: list[str]) -> Any:
    """The option's key's value in force: the deciding --set's, else the option's;
    ConfigError when the option was given and a --set disagrees with it."""
    value, item = decided(overrides, option.key)
    if value is UNDECIDED:
        return option.value
    if option.given and value is not INVALID and value != option.value:
        raise ConfigError(
            [
                Problem(
                    f'{option.flag} {option.value}',
                    None,
                    f'session.{option.key}',
                    f'disagrees with --set {item}',
                    f'{option.flag} or --set {item.partition("=")[0]}, or the same value',
                )
            ]
        )
    return value


def set_by(overrides: list[str], option: SessionOption) -> bool:
    """Whether a --set item decides the option's key."""
    return decided(overrides, option.key)[0] is not UNDECIDED


def with_options(overrides: list[str], options: list[SessionOption]) -> list[str]:
    """The --set items, then each option's `key=value` that no --set decides."""
    return [*overrides, *(o.override() for o in options if not set_by(overrides, o))]
