"""Reading the stack's YAML configuration files into their schemas, and `key.sub=value`
overrides of them.

Every loader (robot, servo calibration, mocap mapping, session) reads its file here, so an
unreadable file, broken YAML or a value the schema refuses is reported the same way
everywhere: `ConfigError`, one line per problem with the file, line and key. Pure Python.
"""

import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel

from swimmer_model.config.schema import ConfigError, Loc, Problem, key_path, validate, yaml_lines

M = TypeVar('M', bound=BaseModel)


class StrictLoader(yaml.SafeLoader):
    """YAML with the YAML 1.2 booleans only: true/false; yes, no, on and off stay strings
    (so `enabled: yes` is refused as not a boolean rather than read as one)."""


StrictLoader.yaml_implicit_resolvers = {
    first: [(tag, regexp) for tag, regexp in resolvers if tag != 'tag:yaml.org,2002:bool']
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
StrictLoader.add_implicit_resolver(
    'tag:yaml.org,2002:bool',
    re.compile(r'^(?:true|True|TRUE|false|False|FALSE)$'),
    list('tTfF'),
)


def load_text(text: str) -> Any:
    """A YAML document with StrictLoader (the overrides' values too)."""
    return yaml.load(text, Loader=StrictLoader)  # noqa: S506 StrictLoader is a SafeLoader


def read_yaml(path: str | Path, what: str = 'YAML file') -> tuple[Any, dict[Loc, int], str]:
    """The parsed document, its key path -> line map and its text; ConfigError if the file
    cannot be read or is not valid YAML."""
    try:
        text = Path(path).read_text()
    except (OSError, UnicodeDecodeError) as exc:
        reason = getattr(exc, 'strerror', None) or str(exc)
        raise ConfigError([Problem(str(path), None, '', f'cannot read: {reason}', what)]) from None
    return (*parse_yaml(text, str(path)), text)


def parse_yaml(text: str, source: str) -> tuple[Any, dict[Loc, int]]:
    """The parsed document and its key path -> line map; ConfigError naming the bad line."""
    try:
        document = load_text(text)
        lines = yaml_lines(yaml.compose(text, Loader=StrictLoader))
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        line = mark.line + 1 if mark is not None else None
        problem = getattr(exc, 'problem', None) or str(exc).splitlines()[0]
        raise ConfigError([Problem(source, line, '', f'not valid YAML: {problem}')]) from None
    return document, lines


def load_model(
    path: str | Path,
    model: type[M],
    overrides: Iterable[str] = (),
    root: Loc = (),
    what: str = 'YAML file',
    context: Mapping[str, Any] | None = None,
) -> tuple[M, str]:
    """The file validated as model (after overrides of the mapping at `root`) and its text."""
    document, lines, text = read_yaml(path, what)
    sources = apply_overrides(document, root, overrides)
    return validate(model, document, str(path), lines, sources, context), text


def apply_overrides(document: Any, root: Loc, overrides: Iterable[str]) -> dict[Loc, str]:
    """Apply `key.sub=value` items (keys relative to root, values parsed as YAML) in place;
    return key path -> '--set item' for the errors to name the override, not the file."""
    sources: dict[Loc, str] = {}
    for item in overrides:
        keys, value = parse_override(item)
        node = document
        for part in root + keys[:-1]:
            if not isinstance(node, dict):
                break
            node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise ConfigError(
                [
                    Problem(
                        f'--set {item}', None, key_path(root + keys), 'its parent is not a mapping'
                    )
                ]
            )
        node[keys[-1]] = value
        sources[root + keys] = f'--set {item}'
    return sources


def parse_override(item: str) -> tuple[tuple[str, ...], Any]:
    """'gait.amplitude=0.5' -> (('gait', 'amplitude'), 0.5); ConfigError if malformed."""
    key, sep, raw = item.partition('=')
    keys = tuple(key.strip().split('.'))
    if not sep or '' in keys:
        raise ConfigError(
            [Problem(f'--set {item}', None, '', 'malformed override', 'KEY.SUB=VALUE')]
        )
    try:
        return keys, load_text(raw)
    except yaml.YAMLError as exc:
        problem = getattr(exc, 'problem', None) or 'not valid YAML'
        raise ConfigError(
            [Problem(f'--set {item}', None, key, f'value is not valid YAML: {problem}')]
        ) from None
