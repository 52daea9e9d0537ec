"""One function per figure of the book; each returns a matplotlib Figure and takes plain data."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

__all__ = ["nominal_power", "weather_check", "trajectories", "step_response"]

CITY_COLORS = {
    "Munich": "#1f77b4", "Amsterdam": "#ff7f0e", "Bratislava": "#2ca02c", "Belgrade": "#d62728",
    "Prague": "#9467bd", "Berlin": "#8c564b", "London": "#e377c2", "Zurich": "#17becf",
}


def nominal_power(sources: pd.DataFrame, targets: pd.DataFrame):
    """Histogram of the nominal heating power of the sampled sources and targets [kW]."""
    fig, ax = plt.subplots(figsize=(7, 3.2))
    bins = np.linspace(0, max(sources.P_nom.max(), targets.P_nom.max()) / 1e3 * 1.05, 25)
    ax.hist(sources.P_nom / 1e3, bins=bins, alpha=0.6, label=f"sources (n={len(sources)})")
    ax.hist(targets.P_nom / 1e3, bins=bins, alpha=0.6, label=f"targets (n={len(targets)})")
    ax.set_xlabel("nominal heating power $P_\\mathrm{nom}$ [kW]")
    ax.set_ylabel("buildings")
    ax.legend(frameon=False)
    ax.set_title("Nominal heating power of the sampled populations")
    fig.tight_layout()
    return fig


def weather_check(comparison: pd.DataFrame):
    """Generated weather (mean over years) against the cities' typical-year figures.

    ``comparison``: rows (city, month) with columns ``T_fig``, ``T_gen``, ``GHI_fig``, ``GHI_gen``,
    ``std_fig``, ``std_gen``.
    """
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2))
    for city, g in comparison.groupby(level="city", sort=False):
        c = CITY_COLORS.get(city, None)
        m = g.index.get_level_values("month")
        for ax, key in zip(axes, ("T", "GHI", "std")):
            ax.plot(m, g[f"{key}_fig"], color=c, lw=1, ls="--")
            ax.plot(m, g[f"{key}_gen"], color=c, lw=0, marker="o", ms=3.5, label=city)
    axes[0].set_ylabel("monthly mean dry-bulb [°C]")
    axes[1].set_ylabel("monthly mean GHI [W/m²]")
    axes[2].set_ylabel("std of daily-mean temperature [K]")
    for ax in axes:
        ax.set_xlabel("month")
        ax.set_xticks(range(1, 13))
    axes[0].legend(fontsize=7, ncol=2, frameon=False)
    fig.suptitle("Weather generator (dots) against the typical-year figures (dashed)", y=1.0)
    fig.tight_layout()
    return fig


def trajectories(runs: dict[str, "object"], ids: list[str], band: pd.DataFrame | None = None):
    """January indoor temperatures under several controls (one panel per control).

    ``runs``: ``{label: SimulationResult}`` over the same period and buildings.
    """
    n = len(runs)
    fig, axes = plt.subplots(n, 1, figsize=(11, 2.5 * n), sharex=True)
    axes = np.atleast_1d(axes)
    for ax, (label, r) in zip(axes, runs.items()):
        t_end = r.index + pd.Timedelta(minutes=15)
        for i, bid in enumerate(ids):
            ax.plot(t_end, r.T[i], lw=0.9, label=bid)
        ax.plot(t_end, r.T_out[0], color="0.6", lw=0.6, label=f"T_out ({ids[0]})")
        if band is not None:
            ax.fill_between(band.index, band.T_low, band.T_up, color="g", alpha=0.08, step="post",
                            label="comfort band")
        ax.set_ylabel("T [°C]")
        ax.set_title(label, fontsize=10, loc="left")
    axes[0].legend(fontsize=7, ncol=len(ids) + 2, frameon=False, loc="upper right")
    fig.tight_layout()
    return fig


def step_response(t_h: np.ndarray, responses: dict[str, np.ndarray], refs: dict[str, dict]):
    """Step responses u 0 -> 0.5 (with minus without step) with the reference points of SPEC §2b."""
    fig, ax = plt.subplots(figsize=(8, 3.4))
    for name, d in responses.items():
        line, = ax.plot(t_h, d, label=f"building {name} (this simulator)")
        r = refs.get(name)
        if r:
            ax.plot([0.25, 1.0, 24.0], r["step"], "x", color=line.get_color(), ms=8,
                    label=f"building {name}: reference FMU")
            ax.axvline(r["t63"], color=line.get_color(), ls=":", lw=1)
    ax.set_xscale("log")
    ax.set_xlabel("time after the step [h] (log)")
    ax.set_ylabel("temperature rise [K]")
    ax.set_title("Step response u: 0 → 0.5; dotted: reference t63")
    ax.legend(fontsize=8, frameon=False)
    fig.tight_layout()
    return fig
