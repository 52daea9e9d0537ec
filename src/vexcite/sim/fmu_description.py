"""What an FMU file holds: its model description, checked to be FMI 2.0 co-simulation, and its variables."""

from __future__ import annotations

import zipfile
from pathlib import Path

import pandas as pd

__all__ = ["FMUError", "read_description", "fmu_variables", "variable_list"]


class FMUError(ValueError):
    """An FMU file that cannot be used as asked (not FMI 2.0 co-simulation, missing variables...)."""


def read_description(path):
    """The model description of the FMI 2.0 co-simulation FMU at ``path`` (fmpy's), checked.

    Raises
    ------
    FileNotFoundError
        If there is no file.
    FMUError
        If it is not an FMU, has no readable model description, or is not FMI 2.0 co-simulation.
    """
    from fmpy import read_model_description

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"FMU file not found: {str(path)!r}")
    if not zipfile.is_zipfile(path):
        raise FMUError(f"{path.name} is not an FMU (an FMU is a zip archive with a modelDescription.xml)")
    import xml.etree.ElementTree as ET

    try:
        with zipfile.ZipFile(path) as z:
            root = ET.fromstring(z.read("modelDescription.xml"))
    except (KeyError, ET.ParseError) as e:
        raise FMUError(f"{path.name} has no readable modelDescription.xml ({e})") from None
    version = root.get("fmiVersion")
    if version != "2.0":
        kinds = [k for k in ("CoSimulation", "ModelExchange", "ScheduledExecution") if root.find(k) is not None]
        raise FMUError(f"{path.name} is an FMI {version} FMU ({', '.join(kinds) or 'no interface'}); "
                       "FMUBuilding runs FMI 2.0 co-simulation FMUs")
    try:
        md = read_model_description(str(path), validate=False)
    except Exception as e:
        raise FMUError(f"{path.name}: cannot read its modelDescription.xml ({e})") from None
    kinds = [k for k, v in (("co-simulation", md.coSimulation), ("model exchange", md.modelExchange)) if v]
    if md.fmiVersion != "2.0" or md.coSimulation is None:
        raise FMUError(f"{path.name} is an FMI {md.fmiVersion} FMU for {' and '.join(kinds) or 'nothing'}; "
                       "FMUBuilding runs FMI 2.0 co-simulation FMUs")
    return md


def fmu_variables(path) -> pd.DataFrame:
    """The variables of an FMU: name, type, causality, variability, unit, start, description."""
    md = read_description(path)
    return pd.DataFrame([{"name": v.name, "type": v.type, "causality": v.causality, "variability": v.variability,
                          "unit": v.unit, "start": v.start, "description": v.description}
                         for v in md.modelVariables])


def variable_list(md, limit: int = 60) -> str:
    """The first ``limit`` variable names of a model description, sorted, for error messages."""
    names = sorted(v.name for v in md.modelVariables)
    shown = ", ".join(names[:limit])
    return shown + (f", ... ({len(names)} in all)" if len(names) > limit else "")
