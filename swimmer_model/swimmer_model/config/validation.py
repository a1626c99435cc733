"""Pydantic validation errors as the stack's one-line config errors."""

from pydantic import ValidationError


def validation_line(error: ValidationError, where: str) -> str:
    """The first problem of a pydantic error as one line naming the key under `where`."""
    first = error.errors()[0]
    location = '.'.join(str(part) for part in first['loc'])
    return f'{where}.{location}: {first["msg"]}' if location else f'{where}: {first["msg"]}'
