"""Per-topic columns as CSV files: one file per topic, exact numbers, NaN as an empty cell.

Pure: the standard library and numpy.
"""

import csv
import math
from pathlib import Path

import numpy as np


def csv_name(topic: str) -> str:
    """The CSV file name of a topic: /swimmer/state -> swimmer.state.csv."""
    return topic.strip('/').replace('/', '.') + '.csv'


def write_csv(tables: dict[str, dict[str, np.ndarray]], directory: str | Path) -> list[Path]:
    """One CSV per topic (its columns, as reader.read_topics gives them) in directory
    (created); return the files written."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    for topic, columns in tables.items():
        path = directory / csv_name(topic)
        with open(path, 'w', newline='') as stream:
            writer = csv.writer(stream)
            writer.writerow(columns)
            writer.writerows(zip(*(_cells(column) for column in columns.values()), strict=True))
        written.append(path)
    return written


def _cells(column: np.ndarray) -> list:
    """Column values for CSV: exact integers and floats (repr round-trips), NaN as empty."""
    if column.dtype.kind == 'f':
        return ['' if math.isnan(v) else repr(v) for v in column.tolist()]
    return column.tolist()
