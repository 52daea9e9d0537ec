"""The built-in model of one building as an FMI 2.0 co-simulation FMU (pythonfmu).

:func:`export_fmu` packs :mod:`vexcite.sim._fmu_slave` (the slave class), the building's fields and
its weather year into an FMU; :data:`vexcite.sim.fmu_mapping.VEXCITE` is its mapping, so
:class:`vexcite.sim.fmu.FMUBuilding` runs it like any building FMU.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

import pandas as pd

from vexcite.buildings import Building
from vexcite.sim.fmu_mapping import building_spec

__all__ = ["export_fmu"]


def export_fmu(building: Building, weather: pd.DataFrame, path, *, validate: bool = True) -> Path:
    """Export the built-in model of ``building`` with the weather year ``weather`` as an FMI 2.0
    co-simulation FMU (pythonfmu); returns the path. Written atomically; checked with fmpy's
    validation unless ``validate=False``. Run it with :class:`FMUBuilding` and :data:`VEXCITE`.
    """
    from pythonfmu import FmuBuilder

    if not isinstance(building, Building):
        raise TypeError(f"building must be a Building, got {type(building).__name__}")
    if not isinstance(weather, pd.DataFrame):
        raise TypeError(f"weather must be a weather frame (pandas DataFrame), got {type(weather).__name__}")
    path = Path(path)
    if path.suffix != ".fmu":
        raise ValueError(f"path must end in .fmu, got {str(path)!r}")
    with tempfile.TemporaryDirectory(prefix="vexcite-export-") as tmp:
        tmp = Path(tmp)
        src = tmp / "src"
        src.mkdir()
        script = src / "vexcite_building.py"
        shutil.copy2(Path(__file__).with_name("_fmu_slave.py"), script)
        spec = {"fields": building_spec(building), "weather_file": "weather.parquet", "id": building.id}
        (src / "building.json").write_text(json.dumps(spec, indent=1))
        weather.to_parquet(src / "weather.parquet")
        out = FmuBuilder.build_FMU(script, dest=tmp / "VexciteBuilding.fmu",
                                   project_files=[src / "building.json", src / "weather.parquet"],
                                   canGetAndSetFMUstate=True)
        if validate:
            from fmpy.validation import validate_fmu

            from vexcite.sim.fmu_description import FMUError

            problems = validate_fmu(str(out))
            if problems:
                raise FMUError(f"the exported FMU does not validate: {problems}")
        path.parent.mkdir(parents=True, exist_ok=True)
        staged = path.with_name(f".{path.name}.tmp")
        shutil.copy2(out, staged)
        os.replace(staged, path)
    return path
