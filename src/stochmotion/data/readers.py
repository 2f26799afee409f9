"""Parsing one release file: comma-separated floats, one frame a line (SPEC 2.1, 2.2, 2.4).

Parsing takes a fast path (pandas' C parser); only when that path fails or its
result does not pass validation does a slow line-by-line pass run, whose only
job is to find the first bad line and say exactly what is wrong with it.
"""

from __future__ import annotations

import io
import math

import numpy as np
import pandas as pd


class DataFormatError(ValueError):
    """A release file or archive is not in the expected format.

    The message names the file, the 1-based line where it applies, and what was
    expected, so that a user can open the file and fix or replace it.
    """


def parse_release_file(data: bytes, n_columns: int, name: str) -> np.ndarray:
    """Parse the bytes of one release file into a (F, n_columns) float64 array.

    Blank lines are skipped (a trailing newline is normal). Raises
    `DataFormatError` naming `name` and the first bad line for: an empty file,
    a line with the wrong number of columns, a non-numeric token, NaN or inf.
    """
    if not data.strip():
        raise DataFormatError(
            f"{name}: file is empty; expected one frame per line of {n_columns} comma-separated numbers"
        )
    try:
        frames = pd.read_csv(
            io.BytesIO(data), header=None, dtype=np.float64, engine="c", skip_blank_lines=True
        ).to_numpy()
    except (ValueError, pd.errors.ParserError):
        frames = None
    if frames is not None and frames.ndim == 2 and frames.shape[1] == n_columns and np.isfinite(frames).all():
        return frames
    _raise_first_problem(data, n_columns, name)
    raise DataFormatError(f"{name}: could not be parsed as {n_columns} comma-separated numbers per line")


def _raise_first_problem(data: bytes, n_columns: int, name: str) -> None:
    """Walk the file line by line and raise a `DataFormatError` at the first bad line."""
    text = data.decode("utf-8", errors="replace")
    for line_number, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        tokens = line.split(",")
        if len(tokens) != n_columns:
            raise DataFormatError(
                f"{name}, line {line_number}: expected {n_columns} comma-separated numbers, found {len(tokens)}"
            )
        for column, token in enumerate(tokens):
            try:
                value = float(token)
            except ValueError:
                raise DataFormatError(
                    f"{name}, line {line_number}, column {column + 1}: expected a number, found {token.strip()!r}"
                ) from None
            if not math.isfinite(value):
                raise DataFormatError(
                    f"{name}, line {line_number}, column {column + 1}: expected a finite number, "
                    f"found {token.strip()!r}"
                )
