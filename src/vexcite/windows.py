"""Windowed samples of source datasets for training (paper §2.3.2).

:class:`WindowDataset` serves (lookback, future weather, future u, target) samples of one split of a
source dataset by index arithmetic over contiguous per-series arrays, never materialising the
windows. A window starting at row ``o`` of a series has the lookback rows ``o .. o+lb-1`` (T, T_out,
Q_dir, Q_dif, u), the known future rows ``o+lb .. o+lb+H-1`` (T_out, Q_dir, Q_dif and u) and the
targets ``T`` of those future rows, i.e. the temperatures at the ends of the H future intervals.

Stacked training (:func:`vexcite.training.train_stacked`) fetches one batch of every member at once:
:class:`StackedWindows` in physical units, :class:`StackedInputs` already in each member's normalised
units and in its first layer's input layout.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from vexcite.datasets import FUTURE_FEATURES, LOOKBACK_FEATURES, SERIES, DatasetError, normalization_stats
from vexcite.checks import integer
from vexcite.weather import STEP_S

__all__ = ["WindowDataset", "StackedWindows", "StackedInputs"]


def _check_series(d: pd.DataFrame, ids: list, split: str, feats: list) -> int:
    """The common length of the series of ``d`` (rows sorted by winter, id, time), checked: every
    series equally long, on the 15-min grid without gaps or repeats, finite values; a window must
    never cross from one building (or winter) into another."""
    if len(ids) == 0:
        raise DatasetError(f"split {split!r} has no rows")
    sizes = d.groupby(["winter", "id"], sort=False).size().to_numpy()
    if len(sizes) != len(ids) or sizes.min() != sizes.max():
        i = int(np.argmax(sizes != sizes[0])) if len(sizes) == len(ids) else 0
        raise DatasetError(f"split {split!r}: series of unequal length ({sizes.min()} to {sizes.max()} rows; "
                           f"series {ids[i]!r} has {sizes[i]}, the first {sizes[0]}); windows would cross "
                           "from one series into the next")
    n = int(sizes[0])
    try:
        t = pd.DatetimeIndex(d["time"]).to_numpy("datetime64[s]").astype(np.int64).reshape(len(ids), n)
    except (TypeError, ValueError) as e:
        raise DatasetError(f"split {split!r}: the time column must hold timestamps ({e})") from None
    step = np.diff(t, axis=1) != STEP_S
    if step.any():
        s, k = np.unravel_index(int(np.argmax(step)), step.shape)
        gap = t[s, k + 1] - t[s, k]
        raise DatasetError(f"split {split!r}: series {ids[s]!r} is not on a gap-free 15-min grid: "
                           f"{gap:g} s from {pd.Timestamp(t[s, k], unit='s')} to the next row (must be {STEP_S} s)")
    vals = d[feats].to_numpy(float)
    bad = ~np.isfinite(vals)
    ui = feats.index("u")
    bad[:, ui] |= (vals[:, ui] < 0.0) | (vals[:, ui] > 1.0)
    if bad.any():
        r, c = np.unravel_index(int(np.argmax(bad)), bad.shape)
        raise DatasetError(f"split {split!r}: column {feats[c]!r} holds {int(bad.sum())} value(s) that are not finite"
                           f"{' or outside [0, 1]' if feats[c] == 'u' else ''}, the "
                           f"first in series {ids[r // n]!r} at {pd.Timestamp(t.ravel()[r], unit='s')}")
    return n


class WindowDataset:
    """Windowed samples of one split of a source dataset, for torch DataLoaders.

    Parameters
    ----------
    df : pandas.DataFrame
        Tidy dataset table (from :func:`generate_source_data` or :func:`load_dataset`).
    split : str
        ``"A"`` (training) or ``"B"`` (validation), or several winters' letters (e.g. ``"AB"``:
        every series of both winters; beyond the paper's protocol).
    lookback, horizon : int
        Window lengths in 15-min steps (96 and 48).
    stride : int
        Keep every ``stride``-th window start of each series (>= 1).
    n_windows : int, optional
        Keep exactly this many of those windows, evenly spaced over them (equal training budgets
        for datasets of different sizes; at most the number the stride gives).

    Notes
    -----
    ``ds[i]`` and ``ds.__getitems__(indices)`` return dicts of float32 tensors:
    ``lookback`` (B, lookback, 5) with columns :data:`LOOKBACK_FEATURES`, ``future_weather``
    (B, horizon, 3) with :data:`FUTURE_FEATURES`, ``future_u`` (B, horizon), ``target`` (B, horizon)
    and ``building`` (B,) the series' building index. All in physical units (T, T_out [degC],
    Q_dir, Q_dif [W/m2], u [-]); the models normalise. The target ``T`` of future row k is the
    temperature at the end of future interval k.
    """

    def __init__(self, df: pd.DataFrame, split: str = "A", lookback: int = 96, horizon: int = 48,
                 stride: int = 1, n_windows: int | None = None):
        import torch

        if not isinstance(df, pd.DataFrame):
            raise TypeError(f"df must be a dataset table (pandas DataFrame), got {type(df).__name__}")
        missing = [c for c in ("id", "winter", "time", *SERIES) if c not in df.columns]
        if missing:
            raise ValueError(f"dataset table lacks columns {missing}")
        have = sorted(map(str, pd.unique(df["winter"])))
        if not isinstance(split, str) or not split or len(set(split)) != len(split) \
                or any(w not in have for w in split):
            raise ValueError(f"split must be 'A' (training), 'B' (validation) or several of the dataset's "
                             f"winters {have} (e.g. 'AB'), got {split!r}")
        for name, v in (("lookback", lookback), ("horizon", horizon), ("stride", stride)):
            if not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {v!r}")
        parts = [df[df["winter"] == w].sort_values(["id", "time"], kind="stable") for w in split]
        d = pd.concat(parts) if len(parts) > 1 else parts[0]
        ids = [(f"{w}:{i}" if len(split) > 1 else str(i)) for w, p_ in zip(split, parts)
               for i in p_["id"].astype(str).unique()]
        feats = list(dict.fromkeys(LOOKBACK_FEATURES + FUTURE_FEATURES + ("u",)))
        n = _check_series(d, ids, split, feats)
        self.ids = ids
        self.lookback, self.horizon, self.stride = int(lookback), int(horizon), int(stride)
        W = self.lookback + self.horizon
        if n < W:
            raise ValueError(f"series of {n} steps are shorter than one window ({W} steps)")
        arr = d[feats].to_numpy(np.float32).reshape(len(ids), n, len(feats))
        self._data = torch.from_numpy(np.ascontiguousarray(arr))
        self._lb_cols = _columns([feats.index(c) for c in LOOKBACK_FEATURES])
        self._fw_cols = _columns([feats.index(c) for c in FUTURE_FEATURES])
        self._u_col = feats.index("u")
        self._T_col = feats.index("T")
        self.series_length = n
        self.windows_per_series = (n - W) // self.stride + 1
        self.normalization = df.attrs.get("normalization") or normalization_stats(df)
        total = len(self.ids) * self.windows_per_series
        self._map = None
        if n_windows is not None:
            if not isinstance(n_windows, (int, np.integer)) or not 1 <= n_windows <= total:
                raise ValueError(f"n_windows must be an integer in [1, {total}] (the windows of split {split!r} "
                                 f"at stride {stride}), got {n_windows!r}")
            if n_windows < total:
                self._map = torch.from_numpy(np.round(np.linspace(0, total - 1, int(n_windows))).astype(np.int64))
        self._len = total if self._map is None else len(self._map)

    def __len__(self) -> int:
        return self._len

    def _raw(self, idx):
        """Window indices into the full strided set (through the ``n_windows`` selection)."""
        return idx if self._map is None else self._map[idx]

    def window_origin(self, i: int) -> tuple[int, int]:
        """(series index, first row) of window ``i``."""
        if not 0 <= int(i) < len(self):
            raise IndexError(f"window index out of range [0, {len(self)})")
        s, j = divmod(int(self._raw(int(i))), self.windows_per_series)
        return s, j * self.stride

    def __getitems__(self, indices):
        import torch

        raw = np.asarray(indices)
        if raw.dtype.kind not in "iu" and not (raw.size == 0 and raw.dtype.kind == "f"):
            raise TypeError(f"window indices must be integers, got dtype {raw.dtype}")
        idx = torch.as_tensor(raw.astype(np.int64), dtype=torch.long)
        if idx.numel() and (idx.min() < 0 or idx.max() >= len(self)):
            raise IndexError(f"window index out of range [0, {len(self)})")
        idx = self._raw(idx)
        s = idx // self.windows_per_series
        o = (idx % self.windows_per_series) * self.stride
        return {**self._split_windows(_gather_windows(self._data, s, o, self.lookback + self.horizon)),
                "building": s}

    def _split_windows(self, win) -> dict:
        """The model inputs and targets of windows ``win`` (B, W, F); views of it where the
        columns are contiguous."""
        lb = self.lookback
        return {"lookback": win[:, :lb, self._lb_cols], "future_weather": win[:, lb:, self._fw_cols],
                "future_u": win[:, lb:, self._u_col], "target": win[:, lb:, self._T_col]}

    def __getitem__(self, i):
        b = self.__getitems__([i])
        return {k: v[0] for k, v in b.items()}

    def batch_sampler(self, batch_size: int, shuffle: bool = True, seed: int = 0, drop_last: bool = False):
        """The batches of window indices :meth:`loader` fetches (shuffled with a seeded generator)."""
        import torch
        from torch.utils.data import BatchSampler, RandomSampler, SequentialSampler

        if not isinstance(batch_size, (int, np.integer)) or batch_size < 1:
            raise ValueError(f"batch_size must be an integer >= 1, got {batch_size!r}")
        if not isinstance(shuffle, (bool, np.bool_)) or not isinstance(drop_last, (bool, np.bool_)):
            raise TypeError(f"shuffle and drop_last must be True or False, got {shuffle!r}, {drop_last!r}")
        g = torch.Generator().manual_seed(integer("seed", seed, lo=0))
        base = RandomSampler(self, generator=g) if shuffle else SequentialSampler(self)
        return BatchSampler(base, batch_size=int(batch_size), drop_last=drop_last)

    def loader(self, batch_size: int, shuffle: bool = True, seed: int = 0, drop_last: bool = False):
        """A torch DataLoader that fetches whole batches by index arithmetic (shuffled across
        buildings with a seeded generator)."""
        from torch.utils.data import DataLoader

        return DataLoader(self, batch_sampler=self.batch_sampler(batch_size, shuffle, seed, drop_last),
                          collate_fn=_identity)


class StackedWindows:
    """Fetches one batch of windows from each of several :class:`WindowDataset` objects in one
    gather, concatenated model-major (stacked training; see :func:`vexcite.training.train_stacked`).

    The datasets must have the same window lengths and series length; their strides, series
    counts and ``n_windows`` selections may differ. Datasets sharing their table are stored once.
    """

    def __init__(self, datasets: list[WindowDataset]):
        import torch

        d0 = datasets[0]
        geo = lambda d: (d._data.shape[1:], d.lookback, d.horizon, d._lb_cols, d._fw_cols)  # noqa: E731
        if any(geo(d) != geo(d0) for d in datasets):
            raise ValueError("stacked datasets must have the same series length and window lengths")
        offset: dict[int, int] = {}
        tables = []
        n_series = 0
        for d in datasets:
            if id(d._data) not in offset:
                offset[id(d._data)] = n_series
                tables.append(d._data)
                n_series += d._data.shape[0]
        self._data = torch.cat(tables) if len(tables) > 1 else tables[0]
        self._off = torch.tensor([offset[id(d._data)] for d in datasets])
        self._wps = torch.tensor([d.windows_per_series for d in datasets])
        self._stride = torch.tensor([d.stride for d in datasets])
        maps = [d._map if d._map is not None else torch.arange(len(d)) for d in datasets]
        self._map = torch.cat(maps)
        self._map_off = torch.tensor(np.concatenate([[0], np.cumsum([len(m) for m in maps])[:-1]]), dtype=torch.long)
        self._d0 = d0

    def __call__(self, index_lists) -> dict:
        d = self._d0
        s, origin, _ = self._locate(index_lists)
        return d._split_windows(_gather_windows(self._data, s, origin, d.lookback + d.horizon))

    def _locate(self, index_lists):
        """(series in the stored table, first row, member) of every window, (B,) long each."""
        import torch

        idx = torch.as_tensor(np.concatenate([np.asarray(i, np.int64) for i in index_lists]))
        sizes = torch.tensor([len(i) for i in index_lists])
        rep = lambda t: torch.repeat_interleave(t, sizes)  # noqa: E731
        g = self._map[rep(self._map_off) + idx]
        wps = rep(self._wps)
        member = torch.repeat_interleave(torch.arange(len(index_lists)), sizes)
        return self._off[member] + g // wps, (g % wps) * rep(self._stride), member


class StackedInputs:
    """One batch of every member's windows already in that member's normalised units and in the
    stacked MLPs' first-layer layout (:meth:`vexcite.models.mlp.StackedMLP.context_from_inputs`).

    Each distinct (table, normalisation) is normalised once, ``(x - mean) / std`` per element: the
    float operations the network applies to a gathered batch, so the inputs are bitwise those of
    :meth:`~vexcite.models.mlp.StackedMLP.context_normalised`; a batch is then two block gathers
    instead of a gather, two normalisations and a concatenation per step.

    Parameters
    ----------
    datasets : list of WindowDataset
        As for :class:`StackedWindows`; their tables' columns must be :data:`LOOKBACK_FEATURES`.
    mean, std : Tensor (M, 5)
        Each member's normalisation of :data:`LOOKBACK_FEATURES` (the network's buffers).

    Notes
    -----
    A call with one list of window indices per member returns, model-major: ``inputs``
    (M * B, lookback * 5 + horizon * 3) normalised, and in physical units ``future_u`` (M * B,
    horizon), ``target`` (M * B, horizon) and ``T_last`` (M * B,), the last lookback temperature.
    """

    def __init__(self, datasets: list[WindowDataset], mean, std):
        import torch

        self._raw = StackedWindows(datasets)
        d0 = self._d0 = datasets[0]
        F = d0._data.shape[2]
        if d0._lb_cols != slice(0, F) or not isinstance(d0._fw_cols, slice):
            raise ValueError("StackedInputs needs tables whose columns are LOOKBACK_FEATURES, in order")
        if tuple(mean.shape) != (len(datasets), F) or tuple(std.shape) != (len(datasets), F):
            raise ValueError(f"mean and std must be ({len(datasets)}, {F}), got {tuple(mean.shape)}, {tuple(std.shape)}")
        first: dict[tuple, int] = {}
        tables, norm_off, n_series = [], [], 0
        for m, d in enumerate(datasets):
            key = (id(d._data), tuple(mean[m].tolist()), tuple(std[m].tolist()))
            if key not in first:
                first[key] = n_series
                tables.append((d._data - mean[m].to(d._data.dtype)) / std[m].to(d._data.dtype))
                n_series += d._data.shape[0]
            norm_off.append(first[key] - int(self._raw._off[m]))
        self._norm = (torch.cat(tables) if len(tables) > 1 else tables[0]).contiguous()
        self._norm_shift = torch.tensor(norm_off)

    def __call__(self, index_lists) -> dict:
        import torch

        d, raw = self._d0, self._raw._data
        s, origin, member = self._raw._locate(index_lists)
        _, n, F = raw.shape
        lb, H = d.lookback, d.horizon
        rows = len(self._norm) * n - (lb + H) + 1
        j = (s + self._norm_shift[member]) * n + origin  # first row of each window in the normalised table
        fw = d._fw_cols
        lb_part = torch.index_select(self._norm.view(-1).as_strided((rows, lb * F), (F, 1)), 0, j)
        fw_part = torch.index_select(self._norm.view(-1).as_strided((rows, H, fw.stop - fw.start), (F, F, 1),
                                                                    lb * F + fw.start), 0, j)
        future = torch.index_select(raw.view(-1).as_strided((len(raw) * n - (lb + H) + 1, H, F), (F, F, 1), lb * F),
                                    0, s * n + origin)
        return {"inputs": torch.cat([lb_part, fw_part.reshape(len(j), -1)], dim=1),
                "future_u": future[:, :, d._u_col], "target": future[:, :, d._T_col],
                "T_last": raw.view(-1)[(s * n + origin + lb - 1) * F + d._T_col]}


def _columns(cols: list[int]):
    """A slice for a run of consecutive columns (indexing with it gives a view), else the list."""
    return slice(cols[0], cols[-1] + 1) if cols == list(range(cols[0], cols[-1] + 1)) else cols


def _gather_windows(data, series, origin, width: int):
    """Windows (B, width, F) of the series table ``data`` (S, n, F): rows ``origin`` to
    ``origin + width`` of series ``series`` (both (B,) long tensors), one block copy per window."""
    S, n, F = data.shape
    data = data.contiguous()
    return data.as_strided((S, n - width + 1, width, F), (n * F, F, F, 1))[series, origin]


def _identity(batch):
    return batch
