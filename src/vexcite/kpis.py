"""Standard key performance indicators of a closed loop, as BOPTEST defines them.

Beside the paper's cost (:mod:`vexcite.evaluation`), building-control benchmarks score a
controller with indicators in physical units (BOPTEST, Blum et al. 2021, "Building optimization
testing framework (BOPTEST) for simulation-based benchmarking of control strategies in buildings"):

- **thermal discomfort** ``tdis`` [K h]: the time integral of the air temperature's distance
  outside the comfort band, per building (one zone);
- **heating energy** ``ener`` [kWh/m2]: the heat delivered, ``P_nom u`` integrated over the period,
  per m2 of heated floor area (every storey's floor: ``n_floors x A_floor``); the heater is ideal,
  so heat delivered is the energy used;
- **peak heating power** ``pdih`` [W/m2] (and ``peak_kW``): the largest 15-min mean of the
  heating power, per m2 of floor area, as BOPTEST's peak district-heating demand (which BOPTEST
  states in kW/m2);
- **computation time ratio** ``time_rat`` [-]: the controller's wall time per control step divided
  by the step (900 s); for a batch of buildings solved together, the batch's time shared equally.

All are computed from a closed loop's 15-min log: ``T`` at the interval ends (the discomfort
integral uses each sample for its interval, as BOPTEST integrates its 15-min data), ``u`` the
interval mean of the heating signal.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from vexcite.checks import finite_array
from vexcite.sim.checks import as_buildings
from vexcite.weather.frames import STEP_S

__all__ = ["KPI_COLUMNS", "kpis", "kpi_rows"]

#: the KPI columns, in the tables' order
KPI_COLUMNS = ("tdis_Kh", "ener_kWh_m2", "pdih_W_m2", "peak_kW", "time_rat")


def kpis(result, buildings) -> pd.DataFrame:
    """BOPTEST's KPIs of each building of a closed loop.

    Parameters
    ----------
    result : vexcite.mpc.loop.LoopResult
        The run (its ``T``, ``u``, ``T_low``, ``T_up``, ``seconds``, ``ids``).
    buildings : list of Building or population frame
        The buildings of the run's rows, in order (their nominal power and floor area).

    Returns
    -------
    DataFrame
        One row per building (index ``id``) with ``tdis_Kh`` [K h], ``ener_kWh_m2`` [kWh/m2],
        ``pdih_W_m2`` [W/m2] (peak 15-min heating power per m2), ``peak_kW`` [kW] and
        ``time_rat`` [-].

    Raises
    ------
    ValueError
        If the buildings do not match the run's rows (count or ids).
    """
    bs = as_buildings(buildings)
    T = finite_array("result.T", result.T, ndim=2)
    u = finite_array("result.u", result.u, lo=0.0, hi=1.0, shape=T.shape)
    if len(bs) != T.shape[0]:
        raise ValueError(f"buildings must be the run's {T.shape[0]} buildings, got {len(bs)}")
    ids = list(result.ids)
    if all(b.id for b in bs) and [b.id for b in bs] != ids:
        raise ValueError(f"buildings must be the run's buildings in its order {ids[:4]}..., got "
                         f"{[b.id for b in bs][:4]}...")
    lo = np.broadcast_to(finite_array("result.T_low", result.T_low), T.shape)
    hi = np.broadcast_to(finite_array("result.T_up", result.T_up), T.shape)
    hours = STEP_S / 3600.0
    dev = np.maximum(0.0, np.maximum(lo - T, T - hi))
    P = np.array([b.P_nom for b in bs])  # [W]
    area = np.array([b.n_floors * b.A_floor for b in bs])  # [m2]
    power = P[:, None] * u  # 15-min mean heating power [W]
    seconds = finite_array("result.seconds", result.seconds, lo=0.0)
    rows = int((getattr(result, "extra", None) or {}).get("batch_rows", T.shape[0]))  # rows solved together
    per_row_s = float(seconds.mean()) / max(1, rows) if seconds.size else 0.0
    return pd.DataFrame({
        "tdis_Kh": dev.sum(axis=1) * hours,
        "ener_kWh_m2": power.sum(axis=1) * hours / 1000.0 / area,
        "pdih_W_m2": power.max(axis=1) / area,
        "peak_kW": power.max(axis=1) / 1000.0,
        "time_rat": np.full(T.shape[0], per_row_s / STEP_S),
    }, index=pd.Index(ids, name="id"))


def kpi_rows(result, buildings, *, labels: dict | None = None) -> list[dict]:
    """One table row per building of a closed loop: ``labels``, the target's id and its KPIs."""
    k = kpis(result, buildings)
    labels = labels or {}
    values = k.to_dict(orient="records")  # by position: the ids repeat over the copies of a batch
    return [{**labels, "target": i, **v} for i, v in zip(k.index, values)]
