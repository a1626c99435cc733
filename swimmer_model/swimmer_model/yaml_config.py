"""Reading the stack's YAML configuration files, and `key.sub=value` overrides of them.

Every config loader (robot, servo calibration, mocap mapping, session) reads its file here,
so an unreadable file or broken YAML is reported the same way everywhere: one line naming
the file, in the loader's own error type. Pure Python.
"""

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
