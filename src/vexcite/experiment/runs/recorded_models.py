"""Trained models kept with a recorded bundle, so that a recording in pieces survives its machine.

At the paper's scale a model family trains for about an hour on 2 cores, and the studies that use
the models (the 2 x 2 table across weathers) run for hours more: more than one session of a machine
whose artifact store is not kept. A bundle therefore keeps, beside its tables, the model files a
later piece needs, exactly as the store wrote them (``data/recorded/<profile>/models/<file>.pt``,
about 0.5 MB per MLP), each named in the manifest with its SHA-256, size, training seconds, and the
commit, date and CPU that trained it. A later piece, on any machine, copies them into its store
(:func:`restore_models`) before it computes: the store's keys name the settings, so a model whose
settings no longer match is never picked up, and a file whose content does not match its hash is
refused, naming it.
"""

from __future__ import annotations

import shutil
from collections.abc import Mapping
from pathlib import Path

from vexcite.io import atomic_write, file_sha256

__all__ = ["MODELS_FOLDER", "copy_models", "restore_models", "RecordedModelMismatch"]

#: the folder of a bundle that holds its model files
MODELS_FOLDER = "models"


class RecordedModelMismatch(ValueError):
    """A recorded model file whose content does not match the hash its manifest names."""


def copy_models(folder: Path, models: Mapping[Path, dict], stamp: dict) -> dict[str, dict]:
    """Copy model files into the bundle ``folder``'s :data:`MODELS_FOLDER` (atomically, each).

    Parameters
    ----------
    folder : path
        The bundle's folder.
    models : mapping
        ``{path of a model file in the store: facts to record with it}`` (e.g. lever, seed,
        ``training_seconds``).
    stamp : dict
        What every record also holds (commit, date, CPU of this recording).

    Returns
    -------
    dict
        ``{file name: record}``: the facts, ``stamp``, ``sha256`` and ``bytes``.

    Raises
    ------
    FileNotFoundError
        If a model file is missing, naming it.
    """
    dest = Path(folder) / MODELS_FOLDER
    dest.mkdir(parents=True, exist_ok=True)
    out = {}
    for path, facts in models.items():
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"model file to record not found: {str(path)!r}")
        atomic_write(dest / path.name, lambda tmp, path=path: shutil.copyfile(path, tmp))
        out[path.name] = {**facts, **stamp, "sha256": file_sha256(dest / path.name),
                          "bytes": (dest / path.name).stat().st_size}
    return out


def restore_models(folder: Path, records: Mapping[str, dict], store_models: Path) -> list[Path]:
    """Copy a bundle's recorded model files into a store's model folder where it lacks them.

    Parameters
    ----------
    folder : path
        The bundle's folder.
    records : mapping
        The manifest's ``model_records`` (``{file name: record with sha256}``).
    store_models : path
        The store's model folder (``<artifacts>/<profile>/models``); a file already there is kept
        (the store is never overwritten: a model of the same key trained on this machine).

    Returns
    -------
    list of Path
        The files copied into the store.

    Raises
    ------
    FileNotFoundError
        If a recorded file named by the manifest is missing from the bundle.
    RecordedModelMismatch
        If a recorded file's content does not match its hash.
    """
    src = Path(folder) / MODELS_FOLDER
    store_models = Path(store_models)
    copied = []
    for name, rec in records.items():
        target = store_models / name
        if target.is_file():
            continue
        path = src / name
        if not path.is_file():
            raise FileNotFoundError(f"the manifest of {str(folder)!r} names the model file {name!r}, "
                                    f"which is not in {str(src)!r}")
        digest = file_sha256(path)
        if digest != rec.get("sha256"):
            raise RecordedModelMismatch(f"recorded model {str(path)!r} has SHA-256 {digest[:12]}..., its manifest "
                                        f"says {str(rec.get('sha256'))[:12]}...: the file was changed or damaged")
        store_models.mkdir(parents=True, exist_ok=True)
        atomic_write(target, lambda tmp, path=path: shutil.copyfile(path, tmp))
        copied.append(target)
    return copied
