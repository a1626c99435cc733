"""The files of a recording: a split recording's parts are named after the first file."""

from pathlib import Path


def part_path(output: Path, index: int) -> Path:
    """Part index of a split recording: run/session.mcap -> run/session_<index>.mcap."""
    return output.with_name(f'{output.stem}_{index}{output.suffix or ".mcap"}')
