"""The chapters' stages: what each chapter computes, cached in the artifact store.

One module (or, for chapter 10, a few) per chapter or group of chapters; see
:mod:`vexcite.experiment` for the list. Stages import the settings floor (profiles, store,
controllers, weather files, declarations) and the library below it, never the run machinery above
them. Each module declares its chapters (:class:`vexcite.experiment.declarations.Chapter`): their
expensive work and the tables a recorded bundle keeps; :func:`declared_chapters` collects them.
"""

from __future__ import annotations

import importlib
import pkgutil

__all__ = ["declared_chapters"]


def declared_chapters():
    """Every chapter the stage modules declare, in the notebooks' order.

    Imports every module of this package (a new chapter's module is found without being listed
    anywhere) and returns their :class:`~vexcite.experiment.declarations.Chapter` s.
    """
    from vexcite.experiment.declarations import registered_chapters

    for info in pkgutil.iter_modules(__path__):
        importlib.import_module(f"{__name__}.{info.name}")
    return registered_chapters()
