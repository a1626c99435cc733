"""`key.sub=value` overrides of a YAML mapping, as the session runner, the launch file and
the simulated hardware take them from the command line. Pure Python."""

import yaml


class OverrideError(ValueError):
    """An override that cannot be applied; the message quotes it."""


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
