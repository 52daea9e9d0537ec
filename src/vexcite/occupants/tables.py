"""Modelica text tables (the CombiTimeTable file format BuilDa's profiles and the reference FMU use).

A file starts with a ``#1`` line (a comment may follow on it), then one or more tables, each a
``double <name>(rows, cols)`` header followed by ``rows`` rows of ``cols`` numbers; ``#`` starts a
comment anywhere. Column 1 is the time, in the unit the reading model expects (BuilDa's profiles and
the reference FMU: minutes of the year).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

__all__ = ["read_modelica_table", "write_modelica_table"]

_HEADER = re.compile(r"^\s*(?:double|float)\s+(\w+)\s*\(\s*(\d+)\s*,\s*(\d+)\s*\)")


def read_modelica_table(path, table: str | None = None, name: str | None = None) -> tuple[str, np.ndarray]:
    """The table ``table`` (None: the first) of a Modelica text table file, checked.

    Parameters
    ----------
    path : path
        The file.
    table : str, optional
        The table's name.
    name : str, optional
        How the messages name the file (default: its path).

    Returns
    -------
    (str, ndarray (rows, cols))
        The table's name and its rows; every value finite, the time column non-decreasing.

    Raises
    ------
    FileNotFoundError
        If there is no such file.
    ValueError
        If the file is not readable text, has no ``#1`` first line, lacks the table, or a row is
        malformed, the rows do not match the header, a value is not finite or the time decreases.
    """
    p = Path(path)
    where = name or str(p)
    if not p.is_file():
        raise FileNotFoundError(f"{where}: profile file not found")
    try:
        lines = p.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as e:
        raise ValueError(f"{where}: profile file is not readable text ({e})") from None
    if not lines or not re.match(r"#1(\s|$)", lines[0].strip()):
        raise ValueError(f"{where}: not a Modelica table file (the first line must be '#1', optionally followed "
                         "by a comment)")
    head = [(i, m) for i, ln in enumerate(lines) if (m := _HEADER.match(ln))]
    match = [(i, m) for i, m in head if table is None or m.group(1) == table]
    if not match:
        raise ValueError(f"{where}: has no table {table!r} (tables found: {[m.group(1) for _, m in head] or 'none'})")
    i, m = match[0]
    found, rows, cols = m.group(1), int(m.group(2)), int(m.group(3))
    if rows < 1 or cols < 2:
        raise ValueError(f"{where}: table {found!r} must have at least 1 row and 2 columns, header says ({rows},{cols})")
    body = []
    for ln in lines[i + 1:]:
        if _HEADER.match(ln) or len(body) == rows:
            break
        s = ln.split("#", 1)[0].strip()
        if s:
            body.append(s)
    try:
        data = np.array([[float(x) for x in re.split(r"[\s,;]+", s)] for s in body], float)
    except ValueError as e:
        raise ValueError(f"{where}: malformed row in table {found!r} ({e})") from None
    if data.ndim != 2 or data.shape != (rows, cols):
        raise ValueError(f"{where}: table {found!r} header says ({rows},{cols}) but the file holds "
                         f"{len(body)} rows of {data.shape[1] if data.ndim == 2 else '?'} numbers")
    if not np.all(np.isfinite(data)):
        raise ValueError(f"{where}: table {found!r} contains non-finite values")
    if np.any(np.diff(data[:, 0]) < 0):
        raise ValueError(f"{where}: the time column of table {found!r} must be non-decreasing")
    return found, data


def write_modelica_table(path, table: str, data: np.ndarray) -> Path:
    """Write ``data`` (rows, cols) as the table ``table`` of a Modelica text table file."""
    if not re.fullmatch(r"\w+", table):
        raise ValueError(f"table must be a Modelica identifier, got {table!r}")
    data = np.asarray(data, float)
    if data.ndim != 2 or data.shape[0] < 1 or data.shape[1] < 2:
        raise ValueError(f"data must be a table of at least 1 row and 2 columns, got shape {data.shape}")
    rows = "\n".join("\t".join(f"{v:.10g}" for v in r) for r in data)
    Path(path).write_text(f"#1\ndouble {table}({data.shape[0]},{data.shape[1]})\n{rows}\n")
    return Path(path)
