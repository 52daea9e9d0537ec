"""Typical-year weather files in a folder, one per city (``<City>.mos`` or ``<City>.epw``), as a BuilDa
clone's ``resources/weatherFiles`` holds them."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

__all__ = ["typical_year_file", "read_typical_year"]


def typical_year_file(folder, city: str) -> Path:
    """The typical-year file of ``city`` in ``folder`` (``.mos`` preferred over ``.epw``).

    Raises
    ------
    FileNotFoundError
        ``folder`` is not a folder, or it holds no file for ``city``.
    """
    d = Path(folder)
    if not d.is_dir():
        raise FileNotFoundError(f"weather folder {str(folder)!r} is not a folder (it must hold <City>.mos or "
                                "<City>.epw typical-year files)")
    for suffix in (".mos", ".epw"):
        if (d / f"{city}{suffix}").is_file():
            return d / f"{city}{suffix}"
    raise FileNotFoundError(f"weather folder {str(folder)!r} has no weather file for {city} ({city}.mos or {city}.epw)")


def read_typical_year(folder, city: str) -> pd.DataFrame:
    """The weather frame of ``city``'s typical-year file in ``folder`` (see :func:`typical_year_file`)."""
    from vexcite.weather.epw import read_epw
    from vexcite.weather.io import read_mos

    f = typical_year_file(folder, city)
    return (read_mos if f.suffix == ".mos" else read_epw)(f, city=city)
