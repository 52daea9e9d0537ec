"""Typical-year weather files of a profile's ``weather_dir`` (``<City>.mos`` or ``<City>.epw``).

A profile with ``weather_dir`` set reads its sources' and targets' weather from such a folder (e.g.
a BuilDa clone's ``resources/weatherFiles``) instead of generating it; the content hashes of the
files (:func:`weather_fingerprint`) then enter every artifact key, so results on real weather never
mix with those on generated weather, nor with other files.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from vexcite.io import file_sha256
from vexcite.weather.folders import read_typical_year, typical_year_file

__all__ = ["weather_file", "weather_fingerprint", "weather_file_hashes", "typical_year_weather", "EPW_READER_REVISION"]


def weather_file(folder: str, city: str) -> Path:
    """The typical-year file of ``city`` in ``folder`` (``.mos`` preferred over ``.epw``; see
    :func:`vexcite.weather.folders.typical_year_file`).

    Raises
    ------
    FileNotFoundError
        ``folder`` is not a folder, or it holds no file for ``city``.
    """
    return typical_year_file(folder, city)


#: Revision of the EPW reader, part of an EPW file's fingerprint: 2 places rows by their own calendar
#: (29 February dropped) and fills short gaps of missing values, so results read from an EPW file by
#: the positional reader before it are not reused. (.mos files read as before: no revision.)
EPW_READER_REVISION = 2


def weather_fingerprint(folder: str) -> dict[str, str]:
    """``{city: sha256 of its file}`` for every city of the source and target grids in ``folder``
    (for an EPW file, with the reader's revision :data:`EPW_READER_REVISION`)."""
    from vexcite.buildings import SOURCE_GRID, TARGET_GRID

    cities = sorted(set(SOURCE_GRID["city"]) | set(TARGET_GRID["city"]))
    out = {}
    for c in cities:
        f = weather_file(folder, c)
        digest = file_sha256(f)[:16]
        out[c] = digest if f.suffix == ".mos" else f"{digest}-epw{EPW_READER_REVISION}"
    return out


def weather_file_hashes(folder: str) -> dict[str, dict[str, str]]:
    """``{city: {"file": its file's name, "sha256": the whole sha256 of its content}}`` for every city of
    the source and target grids in ``folder``: what a recorded run's manifest names its weather by."""
    from vexcite.buildings import SOURCE_GRID, TARGET_GRID

    cities = sorted(set(SOURCE_GRID["city"]) | set(TARGET_GRID["city"]))
    out = {}
    for c in cities:
        f = weather_file(folder, c)
        out[c] = {"file": f.name, "sha256": file_sha256(f)}
    return out


def typical_year_weather(folder: str, cities) -> dict[str, pd.DataFrame]:
    """``{city: weather frame}`` read from the typical-year files in ``folder`` (.mos or .epw)."""
    return {c: read_typical_year(folder, c) for c in cities}
