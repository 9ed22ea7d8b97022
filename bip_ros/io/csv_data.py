"""Demonstrations as CSV files: one row per sample, one column per DoF, no header."""
from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

__all__ = ['DataError', 'load_csv', 'parse_columns']


class DataError(ValueError):
    """Input data that cannot be used; the message is one line naming the file and the reason."""


def load_csv(path) -> np.ndarray:
    """Read a comma-separated file of numbers into a ``(T, D)`` float array.

    Blank lines (and trailing blank lines) are ignored; cells may carry surrounding spaces.

    Raises:
        DataError: missing or unreadable file, no data, a non-numeric cell, a NaN or infinite
        value, or rows of different lengths (each with the line and column concerned).
    """
    p = Path(path)
    if not p.exists():
        raise DataError(f'{p}: no such file')
    if not p.is_file():
        raise DataError(f'{p}: not a file')
    try:
        text = p.read_text(encoding='utf-8-sig')
    except UnicodeDecodeError:
        raise DataError(f'{p}: not a text file') from None
    except OSError as exc:
        raise DataError(f'{p}: cannot read ({exc.strerror or exc})') from None
    rows: list[list[float]] = []
    width = None
    first_line = 0
    for lineno, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        cells = line.split(',')
        if width is None:
            width, first_line = len(cells), lineno
        elif len(cells) != width:
            raise DataError(f'{p}: line {lineno} has {len(cells)} columns, line {first_line} has '
                            f'{width}')
        row = []
        for col, cell in enumerate(cells, start=1):
            cell = cell.strip()
            try:
                value = float(cell)
            except ValueError:
                shown = cell if len(cell) <= 20 else cell[:17] + '...'
                raise DataError(f'{p}: line {lineno} column {col}: not a number: {shown!r}'
                                ) from None
            if not math.isfinite(value):
                raise DataError(f'{p}: line {lineno} column {col}: {cell} is not a finite number')
            row.append(value)
        rows.append(row)
    if not rows:
        raise DataError(f'{p}: no data (empty file)')
    return np.asarray(rows, dtype=float)


_SLICE = re.compile(r'^\s*([+-]?\d+)?\s*:\s*([+-]?\d+)?\s*$')


def parse_columns(spec: str, n_cols: int) -> list[int]:
    """Column indices named by a Python slice ``A:B`` (end exclusive) over ``n_cols`` columns.

    ``0:3``, ``:3``, ``3:`` and negative bounds (``-2:``) are accepted; a single index ``4``
    means ``4:5``. Bounds must lie within ``-n_cols … n_cols``.

    Raises:
        DataError: malformed spec, a bound out of range, or a slice selecting no column.
    """
    n_cols = int(n_cols)
    if n_cols < 1:
        raise DataError(f'columns {spec!r}: the data has no columns')
    text = str(spec).strip()
    if re.fullmatch(r'[+-]?\d+', text):
        start = int(text)
        if not -n_cols <= start < n_cols:
            raise DataError(f'columns {spec!r}: index out of range for {n_cols} columns')
        start %= n_cols
        return [start]
    match = _SLICE.match(text)
    if not match:
        raise DataError(f'columns {spec!r}: expected a slice A:B (end exclusive), e.g. 0:3')
    bounds = []
    for raw in match.groups():
        if raw is None:
            bounds.append(None)
            continue
        value = int(raw)
        if not -n_cols <= value <= n_cols:
            raise DataError(f'columns {spec!r}: bound {value} out of range for {n_cols} columns')
        bounds.append(value)
    picked = list(range(n_cols))[slice(*bounds)]
    if not picked:
        raise DataError(f'columns {spec!r}: selects no column of {n_cols}')
    return picked
