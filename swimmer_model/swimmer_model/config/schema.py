"""Declared configuration schemas: the strict pydantic base, units and ranges, one-line errors.

Every configuration file of the stack (robot, servos, mocap, session with its gait, hardware
and node sections) is a pydantic model built on `Strict`: unknown keys are refused (with the
closest known key suggested), types are strict with the obvious coercion only (an integer
where a number is meant; 'abc', 2.5 for an integer and 'yes' for a bool are refused), floats
must be finite, and each field states its unit and range with `declared`.

`validate(model, data, source, lines)` turns a pydantic ValidationError into `ConfigError`,
whose problems are one line each: `file:line: key.path: what was wrong; allowed: what is`.
`refuse(key, problem, allowed)` raises the same from a model validator for a cross-field
rule, naming the field at fault. Pure (pydantic and PyYAML).
"""

from __future__ import annotations

import difflib
import types
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal, TypeVar

import annotated_types
from pydantic import BaseModel, ConfigDict, Field, ValidationError
from pydantic.fields import FieldInfo
from pydantic_core import PydanticCustomError

M = TypeVar('M', bound=BaseModel)
Loc = tuple[str | int, ...]

_CROSS = 'cross_field'


class Strict(BaseModel):
    """Base of every configuration section: unknown keys refused, strict types, finite floats."""

    model_config = ConfigDict(
        extra='forbid', strict=True, allow_inf_nan=False, frozen=True, validate_default=True
    )


def declared(
    default: Any = ...,
    unit: str = '',
    description: str = '',
    *,
    ge: float | None = None,
    gt: float | None = None,
    le: float | None = None,
    lt: float | None = None,
    dynamic: bool = False,
) -> Any:
    """A field with its unit and range declared (shown in --check, errors and ROS --help);
    dynamic: as a ROS parameter, settable while the node runs."""
    return Field(
        default,
        description=description,
        ge=ge,
        gt=gt,
        le=le,
        lt=lt,
        json_schema_extra={'unit': unit, 'dynamic': dynamic},
    )


@dataclass(frozen=True)
class Problem:
    """One configuration mistake: where (file and line, if known), the key, what, what is
    allowed."""

    source: str
    line: int | None
    key: str
    problem: str
    allowed: str = ''

    def __str__(self) -> str:
        where = f'{self.source}:{self.line}' if self.line else self.source
        allowed = f'; allowed: {self.allowed}' if self.allowed else ''
        key = f' {self.key}:' if self.key else ''
        return f'{where}:{key} {self.problem}{allowed}'


class ConfigError(ValueError):
    """Configuration that cannot be used: one or more problems, one line each."""

    def __init__(self, problems: Sequence[Problem]) -> None:
        self.problems = tuple(problems)
        super().__init__('\n'.join(map(str, self.problems)))


def refuse(key: str, problem: str, allowed: str = '') -> PydanticCustomError:
    """A cross-field rule broken in a model validator, attributed to the field `key` (dotted,
    relative to the model); raise it."""
    return PydanticCustomError(
        _CROSS, '{problem}', {'key': key, 'problem': problem, 'allowed': allowed}
    )


def key_path(loc: Loc) -> str:
    """('robot', 'joints', 0, 'lower') -> 'robot.joints[0].lower'."""
    text = ''
    for part in loc:
        text += f'[{part}]' if isinstance(part, int) else (f'.{part}' if text else str(part))
    return text


def yaml_lines(node: Any, prefix: Loc = ()) -> dict[Loc, int]:
    """Key path -> 1-based line of every key and list item of a composed YAML node."""
    lines: dict[Loc, int] = {}
    if node is None:
        return lines
    if node.tag.endswith(':map'):
        for key, value in node.value:
            path = (*prefix, key.value)
            lines[path] = key.start_mark.line + 1
            lines.update(yaml_lines(value, path))
    elif node.tag.endswith(':seq'):
        for index, value in enumerate(node.value):
            path = (*prefix, index)
            lines[path] = value.start_mark.line + 1
            lines.update(yaml_lines(value, path))
    return lines


def line_of(lines: Mapping[Loc, int], loc: Loc) -> int | None:
    """The line of loc, or of its nearest parent the file has (None if none)."""
    for end in range(len(loc), 0, -1):
        if loc[:end] in lines:
            return lines[loc[:end]]
    return None


def validate(
    model: type[M],
    data: Any,
    source: str,
    lines: Mapping[Loc, int] | None = None,
    sources: Mapping[Loc, str] | None = None,
    context: Mapping[str, Any] | None = None,
    prefix: Loc = (),
) -> M:
    """data validated as model, or ConfigError with one line per problem.

    lines: key path -> line in source; sources: key path -> another source for everything
    under it (an override on the command line); context: what validators may consult
    (another file's facts, e.g. the number of links); prefix: where data sits in the file."""
    try:
        return model.model_validate(data, context=context)
    except ValidationError as error:
        found = problems(model, error, source, lines or {}, sources or {}, prefix)
        raise ConfigError(found) from None


def problems(
    model: type[BaseModel],
    error: ValidationError,
    source: str,
    lines: Mapping[Loc, int],
    sources: Mapping[Loc, str],
    prefix: Loc = (),
) -> list[Problem]:
    """The ValidationError's problems as one-line Problems, one per key; a typo of a required
    key is one problem (the unknown key, with the suggestion), not two."""
    found: dict[str, Problem] = {}
    missing: set[str] = set()
    meant: set[str] = set()
    for item in error.errors():
        loc, field, annotation = _walk(model, tuple(item['loc']))
        kind = item['type']
        ctx = item.get('ctx') or {}
        if kind == _CROSS:
            parts = ctx['key'].split('.') if ctx['key'] else []
            loc = (*loc, *(int(p) if p.isdigit() else p for p in parts))
            problem, allowed = ctx['problem'], ctx['allowed']
        elif kind == 'extra_forbidden':
            suggestion, allowed = _unknown_key(model, loc)
            problem = f'unknown key (did you mean {suggestion!r}?)' if suggestion else 'unknown key'
            if suggestion:
                meant.add(key_path((*prefix, *loc[:-1], suggestion)))
        else:
            problem = _what(kind, item)
            allowed = describe(annotation, field)
        loc = (*prefix, *loc)
        key = key_path(loc)
        if kind == 'missing':
            missing.add(key)
        if key in found:
            continue  # one line per key (a union reports each branch)
        origin = next(
            (s for p, s in sources.items() if loc[: len(p)] == p or p[: len(loc)] == loc), None
        )
        found[key] = Problem(
            origin or source, None if origin else line_of(lines, loc), key, problem, allowed
        )
    return [p for key, p in found.items() if not (key in missing and key in meant)]


def _what(kind: str, item: Mapping[str, Any]) -> str:
    value = item.get('input')
    if kind == 'missing':
        return 'missing'
    shown = repr(value) if not isinstance(value, Mapping) else 'a mapping'
    words = {
        'float_type': 'is not a number',
        'int_type': 'is not an integer',
        'int_from_float': 'is not an integer',
        'bool_type': 'is not true or false',
        'string_type': 'is not a string',
        'list_type': 'is not a list',
        'model_type': 'is not a mapping',
        'dict_type': 'is not a mapping',
        'literal_error': 'is not one of the choices',
        'finite_number': 'is not finite',
        'too_short': 'has too few entries',
        'too_long': 'has too many entries',
    }
    if kind in words:
        return f'{shown} {words[kind]}'
    if kind in ('greater_than', 'greater_than_equal', 'less_than', 'less_than_equal'):
        return f'{shown} is out of range'
    return f'{shown}: {item["msg"]}'


def _unknown_key(model: type[BaseModel], loc: Loc) -> tuple[str, str]:
    """The closest known key ('' if none is close) and the known keys, in words."""
    _, _, annotation = _walk(model, loc[:-1])
    known = list(_model_of(annotation).model_fields) if _model_of(annotation) else []
    close = difflib.get_close_matches(str(loc[-1]), known, n=1, cutoff=0.6)
    return (close[0] if close else ''), 'keys ' + ', '.join(known)


def _walk(model: type[BaseModel], loc: Loc) -> tuple[Loc, Any, Any]:
    """Follow loc through the model: the part that names keys and list items (without the
    union member names pydantic adds), the innermost field's FieldInfo and the annotation
    at the end."""
    annotation: Any = model
    field = None
    kept: list[str | int] = []
    for part in loc:
        inner = _model_of(annotation)
        if inner is not None and part in inner.model_fields:
            field = inner.model_fields[part]
            annotation = field.annotation
        elif isinstance(part, int) and _item_type(annotation) is not None:
            annotation = _item_type(annotation)
        elif isinstance(part, str) and _dict_value(annotation) is not None:
            annotation = _dict_value(annotation)
        elif isinstance(part, str) and inner is None and _is_union(annotation):
            continue  # the name of the union member pydantic tried: not a key
        else:
            kept.append(part)
            continue
        kept.append(part)
    return tuple(kept), field, annotation


def _model_of(annotation: Any) -> type[BaseModel] | None:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    models = [a for a in typing.get_args(annotation) if _model_of(a) is not None]
    return _model_of(models[0]) if len(models) == 1 and _is_union(annotation) else None


def _is_union(annotation: Any) -> bool:
    return typing.get_origin(annotation) in (typing.Union, types.UnionType)


def _item_type(annotation: Any) -> Any:
    if typing.get_origin(annotation) in (list, tuple):
        return typing.get_args(annotation)[0]
    return None


def _dict_value(annotation: Any) -> Any:
    if typing.get_origin(annotation) is dict:
        return typing.get_args(annotation)[1]
    return None


def describe(annotation: Any, field: Any = None) -> str:
    """What a field allows, in words: type, range and unit (e.g. 'a number in (0, 5] Hz')."""
    text = _type_words(annotation)
    if field is not None and typing.get_origin(annotation) not in (list, dict):
        text += _range(field)
        unit = (field.json_schema_extra or {}).get('unit', '') if field is not None else ''
        if unit:
            text += f' {unit}'
    return text


def _type_words(annotation: Any) -> str:
    if annotation is float:
        return 'a number'
    if annotation is int:
        return 'an integer'
    if annotation is bool:
        return 'true or false'
    if annotation is str:
        return 'a string'
    if annotation is type(None):
        return 'null'
    origin = typing.get_origin(annotation)
    if origin is typing.Annotated:
        inner, *metadata = typing.get_args(annotation)
        return _type_words(inner) + _range(FieldInfo.merge_field_infos(*metadata))
    if origin is Literal:
        return 'one of ' + ', '.join(repr(v) for v in typing.get_args(annotation))
    if origin in (list, tuple):
        item = typing.get_args(annotation)[0]
        if typing.get_origin(item) is typing.Annotated:  # the range after the plural
            inner, *metadata = typing.get_args(item)
            ranged = _range(FieldInfo.merge_field_infos(*metadata))
            return f'a list of {_plural(_type_words(inner))}{ranged}'
        return f'a list of {_plural(_type_words(item))}'
    if origin is dict:
        return 'a mapping'
    if _is_union(annotation):
        return ' or '.join(_type_words(a) for a in typing.get_args(annotation))
    model = _model_of(annotation)
    if model is not None:
        return 'a mapping with keys ' + ', '.join(model.model_fields)
    return getattr(annotation, '__name__', str(annotation))


def _plural(words: str) -> str:
    if words.startswith('a mapping'):
        return 'mappings' + words[len('a mapping') :]
    for article in ('a ', 'an '):
        if words.startswith(article):
            return words[len(article) :] + 's'
    return words


def _range(field: Any) -> str:
    low = high = None
    low_open = high_open = False
    for item in field.metadata:
        if isinstance(item, annotated_types.Gt):
            low, low_open = item.gt, True
        elif isinstance(item, annotated_types.Ge):
            low = item.ge
        elif isinstance(item, annotated_types.Lt):
            high, high_open = item.lt, True
        elif isinstance(item, annotated_types.Le):
            high = item.le
    if low is None and high is None:
        return ''
    low_text, high_text = _number_text(low), _number_text(high)
    if high is None:
        return f' {">" if low_open else ">="} {low_text}'
    if low is None:
        return f' {"<" if high_open else "<="} {high_text}'
    return f' in {"(" if low_open else "["}{low_text}, {high_text}{")" if high_open else "]"}'


def _number_text(value: float | None) -> str:
    """An integer as written, a float in its shortest form (0.5, 3.14159)."""
    if value is None:
        return ''
    return str(value) if isinstance(value, int) else f'{value:g}'


def bounds(field: Any) -> tuple[float | None, float | None]:
    """A field's declared (low, high), open or closed alike (for ROS parameter ranges)."""
    low = high = None
    for item in field.metadata:
        for name in ('gt', 'ge'):
            low = getattr(item, name, low)
        for name in ('lt', 'le'):
            high = getattr(item, name, high)
    return low, high
