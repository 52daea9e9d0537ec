"""Compare two artifact stores file by file, leaving out what measures wall time."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import torch

#: names of arrays, columns and fields that hold wall times (they differ from run to run)
TIMING = re.compile(r"seconds|minutes|^date$")


def _strip(x):
    """``x`` (parsed JSON or a torch extra) without its timing fields."""
    if isinstance(x, dict):
        return {k: _strip(v) for k, v in x.items() if not TIMING.search(str(k))}
    if isinstance(x, (list, tuple)):
        return [_strip(v) for v in x]
    return x


def differences(a: Path, b: Path, name: str) -> list[str]:
    """Where the artifact ``name`` of store ``a`` differs from the one of store ``b`` (empty: equal)."""
    fa, fb = a / name, b / name
    out = []
    if name.endswith(".npz"):
        za, zb = np.load(fa, allow_pickle=False), np.load(fb, allow_pickle=False)
        if set(za.files) != set(zb.files):
            return [f"{name}: arrays {sorted(za.files)} != {sorted(zb.files)}"]
        for k in za.files:
            if TIMING.search(k):
                continue
            if k == "meta":
                ma, mb = (_strip(json.loads(bytes(z[k]))) for z in (za, zb))
                if ma != mb:
                    out.append(f"{name}: meta {ma} != {mb}")
            elif not np.array_equal(za[k], zb[k], equal_nan=True):
                d = np.nanmax(np.abs(za[k].astype(float) - zb[k].astype(float)))
                out.append(f"{name}: array {k} differs (largest difference {d:.3g})")
    elif name.endswith(".pt"):
        ma, mb = (torch.load(f, map_location="cpu", weights_only=True) for f in (fa, fb))
        for k in ma["state_dict"]:
            if not torch.equal(ma["state_dict"][k], mb["state_dict"][k]):
                d = (ma["state_dict"][k] - mb["state_dict"][k]).abs().max().item()
                out.append(f"{name}: weights {k} differ (largest difference {d:.3g})")
        if _strip(ma["extra"]) != _strip(mb["extra"]):
            out.append(f"{name}: training records differ")
    elif name.endswith(".csv"):
        da, db = pd.read_csv(fa), pd.read_csv(fb)
        keep = [c for c in da.columns if not TIMING.search(c)]
        try:
            pd.testing.assert_frame_equal(da[keep], db[[c for c in db.columns if not TIMING.search(c)]])
        except AssertionError as e:
            out.append(f"{name}: {str(e).splitlines()[0]}")
    elif name.endswith(".parquet"):
        try:
            pd.testing.assert_frame_equal(pd.read_parquet(fa), pd.read_parquet(fb))
        except AssertionError as e:
            out.append(f"{name}: {str(e).splitlines()[0]}")
    elif fa.read_bytes() != fb.read_bytes():
        out.append(f"{name}: bytes differ")
    return out


def artifacts(store: Path) -> set[str]:
    """The artifacts of a profile's store folder (models, loops, datasets, tables; no logs)."""
    return {str(f.relative_to(store)) for f in store.rglob("*") if f.is_file() and not f.name.startswith(".")
            and f.suffix in (".npz", ".pt", ".csv", ".parquet")}
