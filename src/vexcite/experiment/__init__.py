"""Profiles, the artifact store and the stage functions the chapters call.

This is the only part of the library that knows about profiles and files on disk. Its modules, in
the order of the data flow:

- :mod:`~vexcite.experiment.profiles`: the profiles (``smoke``, ``quick``, ``paper-mlp``, ``paper-mlp-typical``,
  ``paper``) and their
  frozen settings: training and MPC plans, the appendix runs, chapter 10's levers, chapter 11;
- :mod:`~vexcite.experiment.weather_files`: typical-year weather files of a profile's ``weather_dir``;
- :mod:`~vexcite.experiment.store`: the artifact folder, :func:`artifact_key` (the one key rule)
  and :func:`cached` (load if present, else compute, save atomically, reload);
- :mod:`~vexcite.experiment.controllers`: typed specs of the controllers a closed loop runs;
- :mod:`~vexcite.experiment.stages_models`: chapters 1-3 (populations, weather, source datasets,
  the generalized models);
- :mod:`~vexcite.experiment.stages_loops`: chapters 4-9 (closed loops, the zero-shot evaluation,
  the appendix runs);
- :mod:`~vexcite.experiment.beyond` and :mod:`~vexcite.experiment.beyond_tables`: chapter 10;
- :mod:`~vexcite.experiment.data_scale`: chapter 10's cost against the amount of training data;
- :mod:`~vexcite.experiment.across_weather`: chapter 10's configurations trained in one weather and run in
  another (the 2 x 2 table of generated and typical-year weather);
- :mod:`~vexcite.experiment.evidence`: the measured evidence for a profile's reductions
  (``data/evidence/``, ``vexcite evidence``);
- :mod:`~vexcite.experiment.machines`: the same profile's costs on different CPUs (``data/machines/``,
  ``vexcite machine-check``);
- :mod:`~vexcite.experiment.recorded`: recorded runs of larger profiles (``data/recorded/``),
  shown beside the live tables;
- :mod:`~vexcite.experiment.timing`: the stage log of every run (chapter and stage times, the
  machine), the last build's times and the estimates printed while a build runs.

Every public name of these modules is available here: ``from vexcite import experiment as ex``,
then ``ex.closed_loop(P, "pi")``.
"""

from vexcite.experiment import (across_weather, beyond, beyond_tables, chapter_banner, controllers, data_scale, evidence,
                                machines, profiles, recorded, stages_loops, stages_models, store, timing, weather_files)
from vexcite.experiment.across_weather import *  # noqa: F401,F403
from vexcite.experiment.beyond import *  # noqa: F401,F403
from vexcite.experiment.beyond_tables import *  # noqa: F401,F403
from vexcite.experiment.chapter_banner import *  # noqa: F401,F403
from vexcite.experiment.controllers import *  # noqa: F401,F403
from vexcite.experiment.data_scale import *  # noqa: F401,F403
from vexcite.experiment.evidence import *  # noqa: F401,F403
from vexcite.experiment.machines import *  # noqa: F401,F403
from vexcite.experiment.profiles import *  # noqa: F401,F403
from vexcite.experiment.recorded import *  # noqa: F401,F403
from vexcite.experiment.stages_loops import *  # noqa: F401,F403
from vexcite.experiment.stages_models import *  # noqa: F401,F403
from vexcite.experiment.store import *  # noqa: F401,F403
from vexcite.experiment.timing import *  # noqa: F401,F403
from vexcite.experiment.weather_files import *  # noqa: F401,F403

__all__ = [*profiles.__all__, *chapter_banner.__all__, *weather_files.__all__, *store.__all__, *controllers.__all__, *stages_models.__all__,
           *stages_loops.__all__, *beyond.__all__, *across_weather.__all__, *beyond_tables.__all__,
           *data_scale.__all__,
           *recorded.__all__, *evidence.__all__, *machines.__all__, *timing.__all__]
