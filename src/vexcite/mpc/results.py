"""The result of a closed loop: its log, saved and read as one file, and split into copies.

A :class:`LoopResult` holds the evaluation period's 15-min log (see the book's Methods page,
*Evaluation*): ``T`` [degC] at the end of each interval, ``u`` [-] its mean, ``u2`` the interval
mean of u^2, the band ``T_low``/``T_up`` [degC] at each interval's end, the predicted horizon of
every applied plan, and the solve time per step; ``history`` keeps the whole run from the warm-up
on (and the warm-up's schedules).
"""

from __future__ import annotations

import io
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from vexcite.control import StandardSchedule
from vexcite.io import atomic_write
from vexcite.sim.plant import BUILT_IN_PLANT_NAME

__all__ = ["LoopResult", "save_loop", "load_loop", "split_copies", "LOOP_FORMAT", "check_loop_arrays"]

#: format tag of the files :func:`save_loop` writes
LOOP_FORMAT = "vexcite-loop-1"


@dataclass
class LoopResult:
    """Log of the evaluation period (arrays (N, K) over the K steps of [start, end)).

    Attributes
    ----------
    controller : str
        The controller's name.
    ids : list of str
        Building ids of the rows.
    index : DatetimeIndex
        Interval starts of the evaluation period.
    T : ndarray (N, K)
        Air temperature at the end of each interval [degC].
    u, u2 : ndarray (N, K)
        Interval means of the heating signal u [-] and of u^2 [-].
    T_low, T_up : ndarray (K,)
        Comfort band at the end of each interval [degC].
    predictions : ndarray (N, K, H) or None
        Predicted air temperature of each applied plan [degC] (MPC controllers only).
    seconds : ndarray (K,)
        Solve time of each step for all targets together [s].
    fallbacks : int
        Plans that fell back to a default (summed over rows and steps).
    history : dict
        The whole run's ``T``, ``u``, ``T_out``, ``Q_dir``, ``Q_dif`` (N, K_total), its ``index``
        and the warm-up's ``schedule``.
    k0 : int
        Index of the period's first interval in ``history``.
    extra : dict
        ``thetas`` (linear MPC's fits), ``fallback_rows``, ``plant``; ``batch_rows`` and
        ``copies`` after :func:`split_copies`.
    """

    controller: str
    ids: list[str]
    index: pd.DatetimeIndex
    T: np.ndarray
    u: np.ndarray
    u2: np.ndarray
    T_low: np.ndarray
    T_up: np.ndarray
    predictions: np.ndarray | None   # (N, K, H) predicted T of each applied plan
    seconds: np.ndarray              # (K,) solve time of each step for all targets
    fallbacks: int
    history: dict = field(repr=False, default=None)
    k0: int = 0
    extra: dict = field(default_factory=dict)

    @property
    def seconds_per_building_step(self) -> float:
        return float(self.seconds.mean() / len(self.ids))


def check_loop_arrays(T, u, u2, index, ids, name: str = "result") -> None:
    """Raise ``ValueError`` unless a closed loop's logs fit together: ``T``, ``u``, ``u2`` of shape
    (len(ids), len(index)), ``T`` finite [degC], ``u`` and ``u2`` in [0, 1]."""
    shape = (len(ids), len(index))
    for label, a, lo, hi in (("T", T, None, None), ("u", u, 0.0, 1.0), ("u2", u2, 0.0, 1.0)):
        a = np.asarray(a, float)
        if a.shape != shape:
            raise ValueError(f"{name}: {label} has shape {a.shape}, expected (targets, steps) = {shape}")
        bad = ~np.isfinite(a)
        if lo is not None:
            bad |= (a < lo - 1e-12) | (a > hi + 1e-12)
        if bad.any():
            raise ValueError(f"{name}: {label} holds {int(bad.sum())} value(s) that are not finite"
                             f"{' or outside [0, 1]' if lo is not None else ''}")


def save_loop(result: LoopResult, path) -> Path:
    """Write a LoopResult as a compressed .npz atomically (predictions in float32); a result whose
    logs :func:`load_loop` would refuse (:func:`check_loop_arrays`) raises ``ValueError``."""
    check_loop_arrays(result.T, result.u, result.u2, result.index, result.ids, "result")
    h = result.history or {}
    sched = h.get("schedule")
    arrays = {
        "T": result.T, "u": result.u, "u2": result.u2, "T_low": result.T_low, "T_up": result.T_up,
        "seconds": result.seconds,
        "index": pd.DatetimeIndex(result.index).as_unit("ns").asi8,
        "h_T": h.get("T"), "h_u": h.get("u"), "h_T_out": h.get("T_out"), "h_Q_dir": h.get("Q_dir"),
        "h_Q_dif": h.get("Q_dif"),
        "h_index": pd.DatetimeIndex(h["index"]).as_unit("ns").asi8 if "index" in h else None,
        "sched_day": None if sched is None else sched.day_setpoint,
        "sched_setback": None if sched is None else sched.setback,
    }
    if result.predictions is not None:
        arrays["predictions"] = result.predictions.astype(np.float32)
    thetas = (result.extra or {}).get("thetas")
    if thetas:
        arrays["theta_steps"] = np.array(sorted(thetas))
        arrays["thetas"] = np.stack([thetas[k] for k in sorted(thetas)])
    meta = {"controller": result.controller, "ids": list(result.ids), "fallbacks": int(result.fallbacks),
            "k0": int(result.k0), "format": LOOP_FORMAT,
            "extra": {k: (v.tolist() if isinstance(v, np.ndarray) else v)
                      for k, v in (result.extra or {}).items() if k != "thetas"}}
    arrays = {k: v for k, v in arrays.items() if v is not None}

    def write(p):
        buf = io.BytesIO()
        np.savez_compressed(buf, meta=np.frombuffer(json.dumps(meta, default=str).encode(), dtype=np.uint8), **arrays)
        p.write_bytes(buf.getvalue())

    return atomic_write(path, write)


def load_loop(path) -> LoopResult:
    """Read a LoopResult written by :func:`save_loop`; a foreign or incomplete file raises."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"closed-loop result not found: {str(path)!r}")
    try:
        z = np.load(path, allow_pickle=False)
        meta = json.loads(bytes(z["meta"]).decode())
    except Exception as e:
        raise ValueError(f"{path.name} is not a complete closed-loop result ({e})") from None
    if meta.get("format") != LOOP_FORMAT:
        raise ValueError(f"{path.name} is not a vexcite closed-loop result")
    hist = {k[2:]: z[k] for k in ("h_T", "h_u", "h_T_out", "h_Q_dir", "h_Q_dif") if k in z}
    if "h_index" in z:
        hist["index"] = pd.DatetimeIndex(z["h_index"].astype("datetime64[ns]"))
    if "sched_day" in z:
        hist["schedule"] = StandardSchedule(z["sched_day"], z["sched_setback"])
    for k in ("T", "u", "u2", "index"):
        if k not in z:
            raise ValueError(f"{path.name} is not a complete closed-loop result (no {k!r})")
    check_loop_arrays(z["T"], z["u"], z["u2"], z["index"], meta["ids"], path.name)
    extra = dict(meta.get("extra") or {})
    if "thetas" in z:
        extra["thetas"] = {int(k): t for k, t in zip(z["theta_steps"], z["thetas"])}
    return LoopResult(controller=meta["controller"], ids=meta["ids"],
                      index=pd.DatetimeIndex(z["index"].astype("datetime64[ns]")), T=z["T"], u=z["u"],
                      u2=z["u2"], T_low=z["T_low"], T_up=z["T_up"],
                      predictions=z["predictions"] if "predictions" in z else None, seconds=z["seconds"],
                      fallbacks=meta["fallbacks"], history=hist, k0=meta["k0"], extra=extra)


def split_copies(result: LoopResult, copies: int, names: list[str] | None = None) -> list[LoopResult]:
    """Split a batched run (see ``copies`` of :func:`vexcite.mpc.loop.run_closed_loop`) into one result
    per copy.

    Each part keeps the batch's solve time per step (``extra["batch_rows"]`` says how many rows the
    batch had), so per-building times are ``seconds / batch_rows``.
    """
    N = len(result.ids)
    if N % copies:
        raise ValueError(f"{N} rows cannot be split into {copies} copies")
    n = N // copies
    out = []
    for c in range(copies):
        sl = slice(c * n, (c + 1) * n)
        h = dict(result.history)
        for k in ("T", "u", "T_out", "Q_dir", "Q_dif"):
            h[k] = result.history[k][sl]
        sch = result.history.get("schedule")
        if sch is not None:
            h["schedule"] = type(sch)(sch.day_setpoint[sl], sch.setback[sl])
        out.append(LoopResult(
            controller=names[c] if names else result.controller, ids=result.ids[sl], index=result.index,
            T=result.T[sl], u=result.u[sl], u2=result.u2[sl], T_low=result.T_low, T_up=result.T_up,
            predictions=None if result.predictions is None else result.predictions[sl],
            seconds=result.seconds, fallbacks=int(np.asarray(result.extra["fallback_rows"])[sl].sum())
            if "fallback_rows" in result.extra else result.fallbacks,
            history=h, k0=result.k0,
            extra={"batch_rows": int(result.extra.get("batch_rows", N)), "copies": copies,
                   "plant": result.extra.get("plant", BUILT_IN_PLANT_NAME),
                   **({"fallback_rows": np.asarray(result.extra["fallback_rows"])[sl]}
                      if "fallback_rows" in result.extra else {}),
                   **_part_information(result.extra.get("information"), sl, N)}))
    return out


def _part_information(info, sl: slice, N: int) -> dict:
    """The ``information`` entry of a split part: its own rows' where the batch recorded one per row,
    else the batch's own (see :func:`vexcite.forecasts.information_record`)."""
    from vexcite.forecasts import information_record

    if info is None:
        return {}
    if isinstance(info, list) and len(info) == N:
        return information_record(info[sl])
    return {"information": info}
