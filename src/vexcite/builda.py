"""The paper's own simulator, read from a BuilDa clone the user names.

BuilDa (github.com/fabianraisch/BuilDa, GPL-3.0) holds the reference FMU the paper simulates its
buildings with, the eight cities' typical-year weather files and household occupancy profiles.
vexcite does not ship them: it reads them from the folder named by the environment variable
``VEXCITE_BUILDA`` (a clone of the BuilDa repository, or any folder with the same layout)::

    git clone https://github.com/fabianraisch/BuilDa.git
    export VEXCITE_BUILDA=$PWD/BuilDa

Paths inside the folder are BuilDa's own:

- ``resources/FMUs/Model_v1_interiorWalls_Floor_Roof_Pctrl_linux_openmodelica_v2.fmu``: the FMU;
- ``resources/weatherFiles/<City>.mos``: typical-year weather (Modelica TMY3 tables);
- ``resources/internalGainProfiles/<household>_power_with_human_heat.txt`` and
  ``resources/hygienicalWindowOpeningProfiles/<household>_window_opening.txt``: occupants.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["ENV", "FMU_PATH", "WEATHER_DIR", "HOW_TO_GET", "builda_folder", "builda_fmu", "builda_weather_dir",
           "builda_weather_files", "BuildaMissing"]

#: environment variable naming the BuilDa folder
ENV = "VEXCITE_BUILDA"
#: the reference FMU inside the folder
FMU_PATH = "resources/FMUs/Model_v1_interiorWalls_Floor_Roof_Pctrl_linux_openmodelica_v2.fmu"
#: the typical-year weather files inside the folder
WEATHER_DIR = "resources/weatherFiles"
#: how a reader gets the files
HOW_TO_GET = ("clone BuilDa (`git clone https://github.com/fabianraisch/BuilDa.git`) and set "
              f"`{ENV}` to the clone's folder before running")


class BuildaMissing(FileNotFoundError):
    """The BuilDa folder is not named, or lacks a file vexcite needs."""


def builda_folder(required: bool = False) -> Path | None:
    """The folder named by ``VEXCITE_BUILDA`` (checked to hold the reference FMU), or None.

    Parameters
    ----------
    required : bool
        Raise :class:`BuildaMissing` (saying how to get the files) instead of returning None.
    """
    value = os.environ.get(ENV, "").strip()
    if not value:
        if required:
            raise BuildaMissing(f"{ENV} is not set: {HOW_TO_GET}")
        return None
    folder = Path(value).expanduser()
    if not (folder / FMU_PATH).is_file():
        raise BuildaMissing(f"{ENV}={value!r} does not hold BuilDa's reference FMU ({FMU_PATH}); "
                            f"{HOW_TO_GET}")
    return folder.resolve()


def builda_fmu() -> Path:
    """Path of the reference FMU (raises :class:`BuildaMissing` where the folder is not set)."""
    return builda_folder(required=True) / FMU_PATH


def builda_weather_dir() -> Path:
    """Folder of the typical-year ``.mos`` files."""
    d = builda_folder(required=True) / WEATHER_DIR
    if not d.is_dir():
        raise BuildaMissing(f"the BuilDa folder has no {WEATHER_DIR}; {HOW_TO_GET}")
    return d


def builda_weather_files(cities) -> dict[str, Path]:
    """``{city: path of its typical-year .mos file}`` for ``cities``."""
    d = builda_weather_dir()
    out = {}
    for c in cities:
        p = d / f"{c}.mos"
        if not p.is_file():
            raise BuildaMissing(f"the BuilDa folder has no weather file {WEATHER_DIR}/{c}.mos")
        out[c] = p
    return out
