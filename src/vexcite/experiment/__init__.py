"""Profiles, the artifact store, the chapters' stages and the machinery that runs and records them.

This is the only part of the library that knows about profiles and files on disk. It has three
floors, each importing only the ones below it (the contracts in ``pyproject.toml``, checked by the
test suite):

**What a run is** (this folder):

- :mod:`~vexcite.experiment.profiles`: the profiles (``smoke``, ``quick``, ``paper-mlp``,
  ``paper-mlp-typical``, ``paper``) and their frozen settings: training and MPC plans, the appendix
  runs, chapters 10, 11 and 12;
- :mod:`~vexcite.experiment.levers`: chapter 10's levers (a lever is a setting, not a fork);
- :mod:`~vexcite.experiment.weather_files`: typical-year weather files of a profile's ``weather_dir``;
- :mod:`~vexcite.experiment.store`: the artifact folder, :func:`artifact_key` (the one key rule)
  and :func:`cached` (load if present, else compute, save atomically, reload);
- :mod:`~vexcite.experiment.controllers`: typed specs of the controllers a closed loop runs;
- :mod:`~vexcite.experiment.declarations`: what a chapter's stage module declares (its work items
  and the tables a recorded bundle keeps), read by the run machinery;
- :mod:`~vexcite.experiment.chapter_banner`: the line at the top of every chapter.

**The chapters' stages** (:mod:`vexcite.experiment.stages`), one home per chapter or group of chapters:

- :mod:`~vexcite.experiment.stages.models`: chapters 1-3 (populations, weather, source datasets, the
  generalized models);
- :mod:`~vexcite.experiment.stages.loops`: chapters 4-9 (closed loops, the zero-shot evaluation, the
  appendix runs);
- :mod:`~vexcite.experiment.stages.beyond`, :mod:`~vexcite.experiment.stages.beyond_tables`,
  :mod:`~vexcite.experiment.stages.data_scale`, :mod:`~vexcite.experiment.stages.across_weather` and
  :mod:`~vexcite.experiment.stages.weather_pairs`: chapter 10 (its levers, their tables, the cost
  against the amount of training data, the 2 x 2 table of generated and typical-year weather and
  the pairs of profiles it compares);
- :mod:`~vexcite.experiment.stages.reference`: chapter 11 (every controller on the built-in and the
  reference-FMU plant);
- :mod:`~vexcite.experiment.stages.inhabited`: chapter 12 (households and imperfect information).

**The run machinery** (:mod:`vexcite.experiment.runs`):

- :mod:`~vexcite.experiment.runs.timing`: the stage log of every run (chapter and stage times, the
  machine), the last build's times and the estimates printed while a build runs;
- :mod:`~vexcite.experiment.runs.work` and :mod:`~vexcite.experiment.runs.executors`: the expensive
  work as items with dependencies, run in order or on a Ray cluster;
- :mod:`~vexcite.experiment.runs.recorded` and :mod:`~vexcite.experiment.runs.record_parts`: recorded
  runs of larger profiles (``data/recorded/``), shown beside the live tables;
- :mod:`~vexcite.experiment.runs.evidence`: the measured evidence for a profile's reductions
  (``data/evidence/``, ``vexcite evidence``);
- :mod:`~vexcite.experiment.runs.machines`: the same profile's costs on different CPUs
  (``data/machines/``, ``vexcite machine-check``).

Every public name of these modules, except chapters 11's and 12's (``from
vexcite.experiment.stages import reference, inhabited``), is available here: ``from vexcite import
experiment as ex``, then ``ex.closed_loop(P, "pi")``.
"""

from vexcite.experiment import chapter_banner, controllers, levers, profiles, store, weather_files
from vexcite.experiment.chapter_banner import *  # noqa: F401,F403
from vexcite.experiment.controllers import *  # noqa: F401,F403
from vexcite.experiment.levers import *  # noqa: F401,F403
from vexcite.experiment.profiles import *  # noqa: F401,F403
from vexcite.experiment.runs import evidence, machines, recorded, timing
from vexcite.experiment.runs.evidence import *  # noqa: F401,F403
from vexcite.experiment.runs.machines import *  # noqa: F401,F403
from vexcite.experiment.runs.recorded import *  # noqa: F401,F403
from vexcite.experiment.runs.timing import *  # noqa: F401,F403
from vexcite.experiment.stages import across_weather, beyond, beyond_tables, data_scale, loops, models, weather_pairs
from vexcite.experiment.stages.across_weather import *  # noqa: F401,F403
from vexcite.experiment.stages.beyond import *  # noqa: F401,F403
from vexcite.experiment.stages.beyond_tables import *  # noqa: F401,F403
from vexcite.experiment.stages.data_scale import *  # noqa: F401,F403
from vexcite.experiment.stages.loops import *  # noqa: F401,F403
from vexcite.experiment.stages.models import *  # noqa: F401,F403
from vexcite.experiment.stages.weather_pairs import *  # noqa: F401,F403
from vexcite.experiment.store import *  # noqa: F401,F403
from vexcite.experiment.weather_files import *  # noqa: F401,F403

__all__ = [*profiles.__all__, *levers.__all__, *chapter_banner.__all__, *weather_files.__all__, *store.__all__, *controllers.__all__,
           *models.__all__, *loops.__all__, *beyond.__all__, *across_weather.__all__, *beyond_tables.__all__,
           *data_scale.__all__, *weather_pairs.__all__, *recorded.__all__, *evidence.__all__, *machines.__all__, *timing.__all__]
