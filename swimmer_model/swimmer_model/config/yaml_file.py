"""Reading the stack's YAML configuration files, and `key.sub=value` overrides of them.

Every config loader (robot, servo calibration, mocap mapping, session) reads its file here,
so an unreadable file or broken YAML is reported the same way everywhere: one line naming
the file, in the loader's own error type. Pure Python.
"""

from collections.abc import Iterable
from pathlib import Path
from typing import Any

import yaml


class OverrideError(ValueError):
    """An override that cannot be applied; the message quotes it."""


def read_yaml(path: str | Path, error: type[Exception]) -> tuple[Any, str]:
    """The parsed document and its text; error(message) for an unreadable file or bad YAML."""
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise error(f'{path}: cannot read: {exc.strerror}') from None
    try:
        return yaml.safe_load(text), text
    except yaml.YAMLError as exc:
        raise error(f'{path}: not valid YAML: {exc}') from None


def read_section(
    path: str | Path, key: str, overrides: Iterable[str], error: type[Exception]
) -> tuple[dict, str]:
    """The mapping under top-level `key` with the overrides applied, and the file's text;
    error(message) when the file, its YAML, the mapping or an override is bad."""
    document, text = read_yaml(path, error)
    if not isinstance(document, dict) or not isinstance(document.get(key), dict):
        raise error(f'{path}: the top level must be a mapping with a {key!r} key')
    section = document[key]
    try:
        for item in overrides:
            apply_override(section, item)
    except OverrideError as exc:
        raise error(f'{path}: {exc}') from None
    return section, text


def apply_override(mapping: dict, item: str) -> None:
    """Set `key.sub=value` (the value parsed as YAML) in mapping, creating mappings on the way."""
    key, sep, raw = item.partition('=')
    if not sep or not key or '' in key.split('.'):
        raise OverrideError(f'override {item!r}: expected key.sub=value')
    *parents, leaf = key.split('.')
    node = mapping
    for part in parents:
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise OverrideError(f'override {item!r}: {part} is not a mapping')
    try:
        node[leaf] = yaml.safe_load(raw)
    except yaml.YAMLError as error:
        raise OverrideError(f'override {item!r}: value is not valid YAML: {error}') from None
