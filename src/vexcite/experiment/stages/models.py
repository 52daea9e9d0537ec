"""Stages of chapters 1-3: the populations and their weather, the source datasets, the generalized
models; and :func:`train_models`, the one way a stage trains and stores models."""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import pandas as pd

from vexcite.buildings import source_population, target_population
from vexcite.datasets import DatasetError, DatasetSettings, generate_source_data, load_dataset, save_dataset
from vexcite.excitation import SCHEMES, check_scheme
from vexcite.experiment.declarations import Chapter, PlanContext, RecordedTable, WorkItem
from vexcite.experiment.profiles import Profile, get_profile
from vexcite.experiment.store import artifact_dir, artifact_key, cached, cached_together, read_table, save_table, write_table
from vexcite.experiment.weather_files import typical_year_weather
from vexcite.models import ARCHS, ModelSettings, load_model, save_model
from vexcite.progress import stage
from vexcite.training import TrainSettings
from vexcite.weather import synthetic_weather

__all__ = ["DATA_SETTINGS", "TARGET_SETTINGS", "populations", "source_weather", "target_weather", "weather_realism",
           "stored_dataset", "source_datasets", "TrainedModel", "TrainJob", "training_record", "train_models",
           "generalized_models", "validation_metrics", "CH02", "CH03", "SOURCE_DATASETS_ITEM", "training_items"]

#: the profile settings the source datasets depend on (population, weather, dataset settings)
DATA_SETTINGS = ("n_sources", "source_seed", "weather_seed", "weather_revision", "source_weather_years", "dataset")
#: the profile settings a closed loop on the targets depends on (targets, their weather, the loop)
TARGET_SETTINGS = ("n_targets", "target_seed", "weather_seed", "weather_revision", "target_weather_year", "loop")


def populations(profile: str | Profile) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Source and target populations of the profile (saved with the results)."""
    p = get_profile(profile)
    src = source_population(p.n_sources, seed=p.source_seed)
    tgt = target_population(p.n_targets, seed=p.target_seed)
    save_table(src, "population_sources", p)
    save_table(tgt, "population_targets", p)
    return src, tgt


def source_weather(profile: str | Profile, winter: str) -> dict[str, pd.DataFrame]:
    """Weather frames of the source cities for winter ``"A"`` (training) or ``"B"`` (validation)."""
    from vexcite.buildings import SOURCE_GRID

    p = get_profile(profile)
    if winter not in ("A", "B"):
        raise ValueError(f"winter must be 'A' (training) or 'B' (validation), got {winter!r}")
    if p.weather_dir is not None:  # one typical year for both winters, as in the paper
        return typical_year_weather(p.weather_dir, SOURCE_GRID["city"])
    year = p.source_weather_years[0 if winter == "A" else 1]
    return {c: synthetic_weather(c, year, p.weather_seed, revision=p.weather_revision) for c in SOURCE_GRID["city"]}


def target_weather(profile: str | Profile) -> dict[str, pd.DataFrame]:
    """Weather frames of the target cities in the evaluation year."""
    from vexcite.buildings import TARGET_GRID

    p = get_profile(profile)
    if p.weather_dir is not None:
        return typical_year_weather(p.weather_dir, TARGET_GRID["city"])
    return {c: synthetic_weather(c, p.target_weather_year, p.weather_seed, revision=p.weather_revision)
            for c in TARGET_GRID["city"]}


def weather_realism(profile: str | Profile, revision: int | None = None) -> pd.DataFrame:
    """Chapter 1: generated years against each city's typical-year file, on the winter statistics of
    :data:`vexcite.weather.realism.STATISTICS`.

    The generated side is years ``0 .. weather_check_years - 1`` of the profile's weather seed, drawn by
    the generator's ``revision`` (None: the library's default, :data:`vexcite.weather.WEATHER_REVISION`),
    its statistics stored in the artifact store; the typical-year side is read from the profile's
    ``weather_dir``, else from the BuilDa folder (``VEXCITE_BUILDA``), else the committed statistics of
    the files. Returns :func:`vexcite.weather.realism.realism_table`'s table with ``attrs["source"]``
    naming the typical-year side.
    """
    from vexcite.builda import WEATHER_DIR, builda_folder
    from vexcite.weather import CITIES, WEATHER_REVISION, check_revision
    from vexcite.weather.realism import STATISTICS, realism_table, typical_year_statistics, winter_statistics

    p = get_profile(profile)
    revision = WEATHER_REVISION if revision is None else check_revision(revision)
    root = builda_folder(required=False)
    folder = p.weather_dir or (root / WEATHER_DIR if root is not None else None)
    reference = typical_year_statistics(folder)
    key = artifact_key(p.settings("weather_seed", "weather_check_years"), revision, [s.key for s in STATISTICS])
    path = artifact_dir(p) / "weather" / f"realism-r{revision}-{key}.csv"
    path.parent.mkdir(parents=True, exist_ok=True)

    def compute() -> pd.DataFrame:
        with stage(f"winter statistics of {p.weather_check_years} generated years per city (revision {revision})"):
            return pd.DataFrame([{"city": c, "year": y,
                                  **winter_statistics(synthetic_weather(c, y, p.weather_seed, revision=revision))}
                                 for c in CITIES for y in range(p.weather_check_years)])

    generated = cached(path, compute, write_table, read_table)
    out = realism_table(reference, generated)
    out.attrs["source"] = reference.attrs["source"]
    return out


def stored_dataset(path: Path, scheme: str, settings: DatasetSettings) -> pd.DataFrame:
    """A dataset of the store; a corrupt or foreign file raises (it is never silently overwritten)."""
    try:
        return load_dataset(path, scheme=scheme, settings=settings)
    except DatasetError as e:
        raise DatasetError(f"{e}. The artifact store holds a corrupt or foreign file at {path}; "
                           "delete it to have it recomputed") from None


def source_datasets(profile: str | Profile, schemes=SCHEMES, progress: bool = True) -> dict[str, pd.DataFrame]:
    """The source dataset of each scheme, generated once per profile and settings, then loaded.

    Files: ``<artifacts>/<profile>/datasets/<scheme>-<key>.parquet``, ``key`` hashing the settings
    the data depend on (:data:`DATA_SETTINGS`). The missing schemes are generated together.
    """
    p = get_profile(profile)
    schemes = [check_scheme(s) for s in ([schemes] if isinstance(schemes, str) else schemes)]
    key = artifact_key(p.settings(*DATA_SETTINGS))
    d = artifact_dir(p) / "datasets"

    def generate(todo):
        with stage(f"generate the source datasets ({', '.join(todo)})"):
            src, _ = populations(p)
            return generate_source_data(src, source_weather(p, "A"), source_weather(p, "B"), schemes=todo,
                                        settings=p.dataset, progress=progress)

    return cached_together({s: d / f"{s}-{key}.parquet" for s in schemes}, generate, save_dataset,
                           lambda s, path: stored_dataset(path, s, p.dataset))


@dataclass
class TrainedModel:
    """A trained generalized model of the experiment and its training record."""

    #: the source data it was trained on (a scheme, or a lever's data)
    scheme: str
    arch: str
    seed: int
    model: object
    #: per-epoch log of the training
    log: list
    best_epoch: int
    best_val: float
    #: training time [s]
    seconds: float
    #: its file in the store
    path: Path


class TrainJob(NamedTuple):
    """One model a stage needs: its file, how to train it, where it starts from."""

    #: the model file
    path: Path
    #: what the :class:`TrainedModel` reports (data, architecture, seed)
    scheme: str
    arch: str
    seed: int
    settings: ModelSettings
    train_settings: TrainSettings
    #: builds (training set, validation set); called only where the file is missing
    windows: Callable[[], tuple]
    #: recorded in the model file beside the training record
    extra: dict = {}
    #: a trained model to start from (fine-tuning) instead of a fresh initialisation
    init: object = None


def training_record(r, tr, va, ts: TrainSettings, **more) -> dict:
    """What a model file records of its training (log, best epoch, windows, settings)."""
    return {"log": r.log, "best_epoch": r.best_epoch, "best_val": r.best_val, "seconds": r.seconds,
            "n_train_windows": len(tr), "n_val_windows": len(va), "train_settings": ts.to_dict(), **more}


def train_models(jobs: list[TrainJob], *, stacked: bool, group: str, progress: bool = True) -> list[TrainedModel]:
    """The models of ``jobs``: loaded where their files exist, the others trained, saved and loaded.

    ``stacked``: train the missing models together as one stacked network
    (:func:`vexcite.training.train_stacked`, each member as if alone; MLPs only), resumable from
    ``<folder>/<group>-group-<key>.ckpt``; else one after the other with
    :func:`vexcite.training.train`, each saved before the next starts and resumable from its
    ``.ckpt`` beside the model file. A checkpoint is deleted once its models are saved. Models are
    read back with :func:`vexcite.models.load_model`.
    """
    from vexcite.training import train, train_stacked

    def compute(missing: list[int]) -> dict:
        todo = [jobs[i] for i in missing]
        sets = [j.windows() for j in todo]
        more = {"trained_with": len(todo)} if stacked else {}
        with stage(f"train {len(todo)} {group} model{'s' if len(todo) > 1 else ''}"):
            if stacked:
                init = [j.init for j in todo] if any(j.init is not None for j in todo) else None
                rs = train_stacked([j.settings for j in todo], [(tr, va, j.train_settings) for j, (tr, va) in
                                                                  zip(todo, sets)],
                                   init=init, checkpoint=group_checkpoint(todo), progress=progress,
                                   desc=f"{len(todo)} {group} models (stacked)")
            else:
                (j,), ((tr, va),) = todo, sets
                rs = [train(j.settings, tr, va, j.train_settings, checkpoint=j.path.with_suffix(".ckpt"),
                            progress=progress, desc=j.path.stem)]
        return {i: (r.model.cpu(), training_record(r, tr, va, j.train_settings, **more, **j.extra))
                for i, j, r, (tr, va) in zip(missing, todo, rs, sets)}

    def group_checkpoint(todo: list[TrainJob]) -> Path:
        return todo[0].path.parent / f"{group}-group-{artifact_key(sorted(j.path.name for j in todo))}.ckpt"

    def load(i: int, path: Path) -> TrainedModel:
        j = jobs[i]
        model, extra = load_model(path, j.settings)
        return TrainedModel(j.scheme, j.arch, j.seed, model, extra["log"], extra["best_epoch"], extra["best_val"],
                            extra["seconds"], path)

    def save(value, tmp: Path) -> None:
        save_model(value[0], tmp, extra=value[1])

    out: dict[int, TrainedModel] = {}
    for batch in ([list(range(len(jobs)))] if stacked else [[i] for i in range(len(jobs))]):
        missing = [jobs[i] for i in batch if not jobs[i].path.is_file()]
        out.update(cached_together({i: jobs[i].path for i in batch}, compute, save, load))
        if missing:  # saved: the checkpoint is no longer needed
            (group_checkpoint(missing) if stacked else missing[0].path.with_suffix(".ckpt")).unlink(missing_ok=True)
    return [out[i] for i in range(len(jobs))]


def generalized_models(profile: str | Profile, schemes=SCHEMES, archs=ARCHS, seeds=None,
                       progress: bool = True) -> dict[tuple[str, str, int], TrainedModel]:
    """The generalized models (scheme x architecture x seed), trained once per profile and settings.

    A model file ``<artifacts>/<profile>/models/<scheme>-<arch>-s<seed>-<key>.pt`` is keyed by the
    dataset and training settings. The MLPs still to train are trained together as one stacked
    network (:func:`vexcite.training.train_stacked`: each model exactly as if alone); LSTMs and
    Transformers one by one (see :func:`train_models`). An interrupted training resumes from its
    ``.ckpt`` file. ``seeds``: restrict to these seeds (default: all of the plan).
    """
    from vexcite.windows import WindowDataset

    p = get_profile(profile)
    schemes = [check_scheme(s) for s in ([schemes] if isinstance(schemes, str) else schemes)]
    archs = [archs] if isinstance(archs, str) else list(archs)
    data = p.settings(*DATA_SETTINGS)
    d = artifact_dir(p) / "models"
    cache: dict = {}

    def windows(scheme: str, ts: TrainSettings):
        if "data" not in cache:
            cache["data"] = source_datasets(p, progress=progress)
        df = cache["data"][scheme]
        return WindowDataset(df, "A", stride=ts.stride), WindowDataset(df, "B", stride=ts.val_stride)

    out = {}
    for arch in archs:
        plan = p.training.get(arch)
        jobs = []
        for scheme in schemes:
            for seed in (plan.seeds if seeds is None else [s for s in plan.seeds if s in seeds]):
                ts = dataclasses.replace(plan.train, seed=int(seed))
                path = d / f"{scheme}-{arch}-s{seed}-{artifact_key(data, plan.model, ts)}.pt"
                jobs.append(TrainJob(path, scheme, arch, int(seed), plan.model, ts,
                                     lambda scheme=scheme, ts=ts: windows(scheme, ts)))
        n_missing = sum(not j.path.is_file() for j in jobs)
        stacked = arch == "mlp" and n_missing > 1 and not plan.model.dropout
        for tm in train_models(jobs, stacked=stacked, group=arch, progress=progress):
            out[(tm.scheme, arch, tm.seed)] = tm
    return out


def validation_metrics(profile: str | Profile, models: dict) -> pd.DataFrame:
    """Per model of ``models`` (``{(scheme, arch, seed): TrainedModel}``, from
    :func:`generalized_models`): scheme, arch, seed, the best validation loss, the MAE [K] over the
    horizon and 1 h ahead on winter B of the sources (every ``val_stride``-th window of its plan),
    its epochs and training minutes. Cached in the store, keyed by the model files."""
    from vexcite.training import evaluate
    from vexcite.windows import WindowDataset

    p = get_profile(profile)
    key = artifact_key(sorted(m.path.name for m in models.values()))

    def compute() -> pd.DataFrame:
        data = source_datasets(p, progress=False)
        sets: dict = {}
        rows = []
        with stage(f"validation metrics of {len(models)} models"):
            for (s, a, seed), m in models.items():
                stride = p.training.get(a).train.val_stride
                if (s, stride) not in sets:
                    sets[(s, stride)] = WindowDataset(data[s], "B", stride=stride)
                ev = evaluate(m.model, sets[(s, stride)])
                rows.append({"arch": a, "scheme": s, "seed": seed, "val_loss": m.best_val, "val_mae": ev["mae"],
                             "val_mae_1h": ev["mae_1h"], "epochs": len(m.log), "minutes": m.seconds / 60})
        return pd.DataFrame(rows)

    return cached(artifact_dir(p) / f"validation_metrics-{key}.csv", compute, write_table, read_table)


#: chapter 2: excitation and the source datasets
CH02 = Chapter("02_excitation_and_source_data", group="02 data")
#: chapter 3: the generalized models (a recorded bundle keeps their training and the response test)
CH03 = Chapter("03_pretraining", group="03 models",
               tables=(RecordedTable("ch03_training_summary"), RecordedTable("ch03_training_per_seed"),
                       RecordedTable("ch03_response_test")))
#: the work item that simulates the source datasets
SOURCE_DATASETS_ITEM = "source datasets"


@CH02.declares_work
def _source_work(p: Profile, context: PlanContext) -> list[WorkItem]:
    return [CH02.item(SOURCE_DATASETS_ITEM, functools.partial(source_datasets, progress=False), cpus=1)]


def training_items(p: Profile, arch: str) -> list[str]:
    """The names of the work items that train ``p``'s generalized models of architecture ``arch``
    (the MLPs: one item, all of them as one stacked network; the others: one item per scheme and seed)."""
    if arch == "mlp":
        return ["train mlp (stacked)"]
    return [f"train {arch} {scheme} s{seed}" for scheme in SCHEMES for seed in p.training.get(arch).seeds]


def _validation(profile: str | Profile, progress: bool = False) -> None:
    """Chapter 3's validation metrics of every generalized model (as the chapter computes them)."""
    validation_metrics(profile, generalized_models(profile, progress=progress))


@CH03.declares_work
def _training_work(p: Profile, context: PlanContext) -> list[WorkItem]:
    items = []
    for arch in ARCHS:
        if arch == "mlp":  # all MLPs as one stacked network, as chapter 3 trains them
            items.append(CH03.item(training_items(p, arch)[0],
                                   functools.partial(generalized_models, archs=["mlp"], progress=False),
                                   [SOURCE_DATASETS_ITEM], cpus=2, gpu=True))
            continue
        names = iter(training_items(p, arch))
        for scheme in SCHEMES:
            for seed in p.training.get(arch).seeds:  # one by one, as chapter 3 trains them
                items.append(CH03.item(next(names), functools.partial(generalized_models, schemes=[scheme],
                                                                      archs=[arch], seeds=[int(seed)], progress=False),
                                       [SOURCE_DATASETS_ITEM], cpus=1, gpu=True))
    items.append(CH03.item("validation metrics", functools.partial(_validation, progress=False),
                           [n for a in ARCHS for n in training_items(p, a)]))
    return items
