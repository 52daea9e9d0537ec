"""One function per figure of the book; each returns a matplotlib Figure and takes plain data."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

__all__ = ["ARCH_LABELS", "SCHEME_LABELS", "nominal_power", "weather_check", "trajectories", "fmu_parity", "step_response", "excitation_signals",
           "coverage_histograms", "learning_curves", "response_bars", "closed_loop_trajectories", "cost_boxplots",
           "accuracy_vs_cost", "discomfort_vs_heating", "mae_bars", "weekly_costs", "lever_gaps",
           "plant_trajectories", "data_scale"]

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


def fmu_parity(r_fmu, r_sim):
    """Indoor temperature and heating signal of one building through the FMU path and the built-in
    simulator (top), and their difference (bottom, log scale)."""
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(11, 5), sharex=True, gridspec_kw={"height_ratios": [2, 1]})
    t = r_sim.index + pd.Timedelta(minutes=15)
    ax.plot(t, r_sim.T[0], lw=2.5, color="0.75", label="built-in Simulator: T")
    ax.plot(t, r_fmu.T[0], lw=0.9, color="C3", label="exported FMU via FMUBuilding: T")
    axu = ax.twinx()
    axu.plot(t, r_fmu.u[0], lw=0.6, color="C0", alpha=0.6)
    axu.set_ylabel("u (FMU run, 15-min mean)", color="C0")
    axu.set_ylim(0, 1.05)
    ax.set_ylabel("T [°C]")
    ax.legend(fontsize=8, frameon=False, loc="upper left")
    d = np.abs(r_fmu.T[0] - r_sim.T[0])
    ax2.semilogy(t, np.maximum(d, 1e-18), lw=0.8, color="k")
    ax2.axhline(1e-6, color="C3", ls="--", lw=0.8, label="1e-6 K")
    ax2.set_ylabel("|ΔT| [K]")
    ax2.legend(fontsize=8, frameon=False)
    fig.tight_layout()
    return fig


def step_response(t_h: np.ndarray, responses: dict[str, np.ndarray], refs: dict[str, dict]):
    """Step responses u 0 -> 0.5 (with minus without step) with the reference FMU's points (the
    book's Methods page, *The building model*)."""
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


SCHEME_LABELS = {"standard": "standard operation", "prbs": "PRBS", "ramp": "ramp",
                 "random_walk": "random walk"}


def excitation_signals(signals: dict[str, np.ndarray], fine: dict[str, np.ndarray] | None = None,
                       substeps: int = 10):
    """Fig. 3: the heating signal of each scheme over a few days, x axis in 15-min index steps.

    ``signals``: {scheme: u per 15-min step}; ``fine``: optional {scheme: u per sub-step} drawn as
    a thin step line (the PRBS acts at 90 s).
    """
    n = len(signals)
    fig, axes = plt.subplots(n, 1, figsize=(10, 1.6 * n + 0.6), sharex=True)
    for ax, (s, u) in zip(np.atleast_1d(axes), signals.items()):
        k = np.arange(len(u))
        if fine and s in fine:
            f = fine[s]
            ax.step(np.arange(len(f)) / substeps, f, where="post", lw=0.5, color="0.6",
                    label="90 s signal")
        ax.step(k, u, where="post", lw=1.2, label="15-min mean")
        ax.set_ylim(-0.05, 1.05)
        ax.set_ylabel("u [-]")
        ax.set_title(SCHEME_LABELS.get(s, s), fontsize=10, loc="left")
        if fine and s in fine:
            ax.legend(fontsize=7, frameon=False, loc="upper right", ncol=2)
    np.atleast_1d(axes)[-1].set_xlabel("index (15-min steps)")
    fig.tight_layout()
    return fig


def coverage_histograms(data: dict[str, "pd.DataFrame"], bins: int = 40):
    """State-action coverage per scheme: 2D histograms of (u, T) and (u, T - T_out), log colour."""
    from matplotlib.colors import LogNorm

    n = len(data)
    fig, axes = plt.subplots(2, n, figsize=(3.1 * n, 5.8), sharex=True, sharey="row")
    T_all = np.concatenate([d["T"].to_numpy() for d in data.values()])
    dT_all = np.concatenate([(d["T"] - d["T_out"]).to_numpy() for d in data.values()])
    yb = [np.linspace(np.percentile(T_all, 0.5), np.percentile(T_all, 99.5), bins),
          np.linspace(np.percentile(dT_all, 0.5), np.percentile(dT_all, 99.5), bins)]
    xb = np.linspace(0, 1, 21)
    for j, (s, d) in enumerate(data.items()):
        for i, y in enumerate((d["T"].to_numpy(), (d["T"] - d["T_out"]).to_numpy())):
            ax = axes[i, j]
            h = ax.hist2d(d["u"].to_numpy(), y, bins=[xb, yb[i]], norm=LogNorm(), cmap="viridis")
            if i == 0:
                ax.set_title(SCHEME_LABELS.get(s, s), fontsize=10)
            if j == 0:
                ax.set_ylabel("T [°C]" if i == 0 else "T − T_out [K]")
            if i == 1:
                ax.set_xlabel("u (15-min mean) [-]")
    fig.colorbar(h[3], ax=axes, shrink=0.6, label="samples (15-min steps)")
    return fig


ARCH_LABELS = {"mlp": "MLP", "lstm": "LSTM", "transformer": "Transformer"}


def learning_curves(logs: dict[tuple[str, str], list[dict]]):
    """Training (dashed) and validation (solid) loss per epoch; one panel per architecture."""
    archs = list(dict.fromkeys(a for _, a in logs))
    fig, axes = plt.subplots(1, len(archs), figsize=(4.2 * len(archs), 3.4), squeeze=False)
    colors = dict(zip(SCHEME_LABELS, plt.rcParams["axes.prop_cycle"].by_key()["color"]))
    for ax, arch in zip(axes[0], archs):
        for (scheme, a), log in logs.items():
            if a != arch:
                continue
            ep = [r["epoch"] + 1 for r in log]
            c = colors.get(scheme)
            ax.plot(ep, [r["train_loss"] for r in log], ls="--", color=c, lw=1)
            ax.plot(ep, [r["val_loss"] for r in log], ls="-", color=c, lw=1.5, marker="o", ms=3,
                    label=SCHEME_LABELS.get(scheme, scheme))
        ax.set_yscale("log")
        ax.set_xlabel("epoch")
        ax.set_title(ARCH_LABELS.get(arch, arch), fontsize=10)
    axes[0][0].set_ylabel("MSE (normalised T)")
    axes[0][0].legend(fontsize=8, frameon=False)
    fig.suptitle("Learning curves (seed 0): validation solid, training dashed", fontsize=10)
    fig.tight_layout()
    return fig


def response_bars(table: "pd.DataFrame"):
    """Predicted vs true 12-h response to u = 1 vs u = 0, per model (columns arch, scheme,
    predicted_12h, predicted_std, true_12h)."""
    fig, ax = plt.subplots(figsize=(9, 3.4))
    schemes = list(dict.fromkeys(table.scheme))
    archs = list(dict.fromkeys(table.arch))
    w = 0.8 / len(archs)
    x = np.arange(len(schemes))
    for i, a in enumerate(archs):
        t = table[table.arch == a].set_index("scheme").reindex(schemes)
        ax.bar(x + (i - (len(archs) - 1) / 2) * w, t.predicted_12h, w, yerr=t.get("predicted_std"),
               capsize=2, label=ARCH_LABELS.get(a, a))
    true = table.groupby("scheme", sort=False).true_12h.mean().reindex(schemes)
    ax.scatter(x, true, marker="_", s=900, color="k", zorder=3, label="plant (true)")
    ax.set_xticks(x, [SCHEME_LABELS.get(s, s) for s in schemes])
    ax.set_ylabel("ΔT after 12 h [K]")
    ax.set_title("Response test: u = 1 vs u = 0 for 12 h (source validation windows)", fontsize=10)
    ax.legend(fontsize=8, frameon=False, ncol=4)
    fig.tight_layout()
    return fig


def closed_loop_trajectories(runs: dict, i: int = 0, days: float | None = 7.0, every: int = 8,
                             shaded: tuple[str, ...] = ()):
    """Fig. 7: indoor temperature and heating signal of target ``i`` under several controllers.

    ``runs``: {label: LoopResult}. For the labels in ``shaded`` the predicted horizons of every
    ``every``-th applied plan are drawn as translucent lines.
    """
    n = len(runs)
    fig, axes = plt.subplots(n, 1, figsize=(11, 2.4 * n), sharex=True, squeeze=False)
    for ax, (label, r) in zip(axes[:, 0], runs.items()):
        K = len(r.index) if days is None else min(len(r.index), int(days * 96))
        t_end = r.index[:K] + pd.Timedelta(minutes=15)
        ax.fill_between(t_end, r.T_low[:K], r.T_up[:K], step="pre", color="g", alpha=0.10, lw=0,
                        label="comfort band")
        if label in shaded and r.predictions is not None:
            H = r.predictions.shape[2]
            for k in range(0, K, every):
                tt = r.index[k] + pd.Timedelta(minutes=15) * np.arange(1, H + 1)
                ax.plot(tt, r.predictions[i, k], color="tab:orange", alpha=0.25, lw=0.6)
            ax.plot([], [], color="tab:orange", alpha=0.6, lw=0.8, label=f"predicted horizons (every {every * 15} min)")
        ax.plot(t_end, r.T[i, :K], color="tab:blue", lw=1.2, label="T")
        ax.set_ylabel("T [°C]")
        ax.set_ylim(min(15.5, np.nanmin(r.T[i, :K]) - 0.5), max(25, np.nanmax(r.T[i, :K]) + 0.5))
        ax2 = ax.twinx()
        ax2.step(r.index[:K], r.u[i, :K], where="post", color="tab:red", lw=0.7, alpha=0.7)
        ax2.set_ylim(0, 3)
        ax2.set_yticks([0, 0.5, 1])
        ax2.set_ylabel("u", color="tab:red")
        ax.set_title(label, loc="left", fontsize=10)
        ax.set_xlim(r.index[0], t_end[-1])
        ax.legend(fontsize=7, frameon=False, loc="upper right", ncol=3)
    fig.tight_layout()
    return fig


def cost_boxplots(table: "pd.DataFrame", paper: "pd.DataFrame | None" = None):
    """Fig. 4: total MPC cost per target (log scale), box per (architecture, scheme).

    ``table``: one row per (arch, scheme, target) with column ``total`` (mean over seeds).
    ``paper``: optional Table 3 means, drawn as black diamonds.
    """
    archs = list(dict.fromkeys(table.arch))
    schemes = list(SCHEME_LABELS)
    fig, ax = plt.subplots(figsize=(11, 4))
    w = 0.8 / len(archs)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, a in enumerate(archs):
        data, pos = [], []
        for j, s in enumerate(schemes):
            v = table[(table.arch == a) & (table.scheme == s)].total.to_numpy()
            if len(v):
                data.append(v)
                pos.append(j + (i - (len(archs) - 1) / 2) * w)
        bp = ax.boxplot(data, positions=pos, widths=w * 0.9, patch_artist=True, showfliers=True,
                        flierprops={"markersize": 3})
        for b in bp["boxes"]:
            b.set_facecolor(colors[i]); b.set_alpha(0.6)
        ax.plot([], [], color=colors[i], lw=8, alpha=0.6, label=ARCH_LABELS.get(a, a))
        if paper is not None:
            pm = paper[paper.arch == a].set_index("scheme").reindex(schemes).total.to_numpy()
            ax.scatter(np.arange(len(schemes)) + (i - (len(archs) - 1) / 2) * w, pm, marker="D", s=18,
                       color="k", zorder=5, label="paper (mean)" if i == 0 else None)
    ax.set_yscale("log")
    ax.set_xticks(range(len(schemes)), [SCHEME_LABELS[s] for s in schemes])
    ax.set_xlabel("pretraining data (excitation scheme)")
    ax.set_ylabel("total MPC cost per target (log)")
    ax.legend(fontsize=8, frameon=False, ncol=4)
    fig.tight_layout()
    return fig


def accuracy_vs_cost(per: "pd.DataFrame"):
    """Fig. 5: 1 h-ahead MAE vs total MPC cost per target, per architecture, both test sets (log-log)."""
    archs = list(dict.fromkeys(per.arch))
    fig, axes = plt.subplots(2, len(archs), figsize=(4.0 * len(archs), 7), squeeze=False, sharey=True)
    markers = {"standard": "o", "prbs": "s", "ramp": "^", "random_walk": "D"}
    for j, a in enumerate(archs):
        for i, (col, title) in enumerate((("mae_standard", "standard-operation test set (1)"),
                                          ("mae_mpc", "MPC-based test set (2)"))):
            ax = axes[i, j]
            for s, m in markers.items():
                d = per[(per.arch == a) & (per.scheme == s)]
                ax.scatter(d[col], d.total, marker=m, s=14, alpha=0.7, label=SCHEME_LABELS[s])
            ax.set_xscale("log"); ax.set_yscale("log")
            ax.set_title(f"{ARCH_LABELS.get(a, a)}: {title}", fontsize=9)
            ax.set_xlabel("MAE 1 h ahead [K] (log)")
            if j == 0:
                ax.set_ylabel("total MPC cost (log)")
    axes[0, 0].legend(fontsize=7, frameon=False)
    fig.tight_layout()
    return fig


def discomfort_vs_heating(per: "pd.DataFrame", w0: float = 1.0, w1: float = 1.0):
    """Fig. 6: discomfort (log) vs heating activity per target and method, iso-cost lines, means."""
    fig, ax = plt.subplots(figsize=(8, 5))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    h_all = per.heating.to_numpy()
    hx = np.linspace(h_all.min() * 0.9, h_all.max() * 1.05, 200)
    for i, (m, d) in enumerate(per.groupby("method", sort=False)):
        c = colors[i % len(colors)]
        ax.scatter(d.heating, np.maximum(d.discomfort, 1e-2), s=16, alpha=0.6, color=c, label=m)
        mh, md = d.heating.mean(), d.discomfort.mean()
        ax.scatter([mh], [max(md, 1e-2)], marker="*", s=260, color=c, edgecolor="k", zorder=5)
        total = w0 * md + w1 * mh
        y = (total - w1 * hx) / w0
        ok = y > 1e-2
        ax.plot(hx[ok], y[ok], ls=":", color=c, lw=1)
    ax.set_yscale("log")
    ax.set_xlabel("heating activity Σu²")
    ax.set_ylabel("thermal discomfort Σε² (log)")
    ax.set_title("Per target; stars: means; dotted: constant total cost through each mean", fontsize=9)
    ax.legend(fontsize=8, frameon=False)
    fig.tight_layout()
    return fig


def mae_bars(table: "pd.DataFrame"):
    """Appendix D: MAE per model on both test sets (bars: mean over targets; dots: targets), log."""
    fig, ax = plt.subplots(figsize=(8, 3.6))
    models = list(dict.fromkeys(table.model))
    for j, (col, lab) in enumerate((("mae_standard", "standard-operation test set (1)"),
                                    ("mae_mpc", "MPC-based test set (2)"))):
        x = np.arange(len(models)) + (j - 0.5) * 0.38
        means = [table[table.model == m][col].mean() for m in models]
        ax.bar(x, means, 0.36, alpha=0.6, label=lab)
        for xi, m in zip(x, models):
            v = table[table.model == m][col].to_numpy()
            ax.scatter(np.full(len(v), xi), v, s=8, color="k", alpha=0.5, zorder=3)
    ax.set_yscale("log")
    ax.set_xticks(range(len(models)), models)
    ax.set_ylabel("MAE 1 h ahead [K] (log)")
    ax.legend(fontsize=8, frameon=False)
    fig.tight_layout()
    return fig


def weekly_costs(weekly: "pd.DataFrame"):
    """Appendix E: mean total cost per week and method."""
    fig, ax = plt.subplots(figsize=(8, 3.4))
    for m, d in weekly.groupby("method", sort=False):
        ax.plot(d.week, d.total, marker="o", label=m)
    ax.set_xlabel("week")
    ax.set_ylabel("mean total cost per target")
    ax.legend(fontsize=8, frameon=False)
    fig.tight_layout()
    return fig


def lever_gaps(tab: pd.DataFrame):
    """Gap to the oracle [%] per configuration with its 95 % bootstrap interval (horizontal bars),
    coloured by kind (baseline, paper protocol, zero-shot lever, target data)."""
    colors = {"baseline": "0.55", "paper": "C0", "zero-shot": "C2", "target data": "C1"}
    t = tab.iloc[::-1]
    fig, ax = plt.subplots(figsize=(9, 0.38 * len(t) + 1.2))
    y = np.arange(len(t))
    ax.barh(y, t["gap [%]"], color=[colors.get(k, "C7") for k in t["kind"]], alpha=0.85)
    ax.errorbar(t["gap [%]"], y, xerr=[t["gap [%]"] - t["gap lo"], t["gap hi"] - t["gap [%]"]],
                fmt="none", ecolor="k", lw=0.8, capsize=2)
    ax.set_yticks(y, t["configuration"], fontsize=8)
    ax.axvline(0, color="k", lw=0.8)
    for v in (5, 10):
        ax.axvline(v, color="C3", lw=0.6, ls=":")
    ax.set_xlabel("January cost above the oracle MPC [%] (95 % bootstrap over targets)")
    handles = [plt.Rectangle((0, 0), 1, 1, color=c, alpha=0.85) for c in colors.values()]
    ax.legend(handles, list(colors), fontsize=7, frameon=False, loc="lower right")
    fig.tight_layout()
    return fig


def plant_trajectories(runs: dict, targets: list[int], days: float = 7.0):
    """The same controllers on two plants: indoor temperature and heating signal of some targets.

    ``runs``: ``{controller label: {plant label: LoopResult}}`` (two plants, drawn solid and
    dashed); one row per (target, controller), the first ``days`` days of the period.
    """
    rows = [(i, c) for i in targets for c in runs]
    fig, axes = plt.subplots(len(rows), 1, figsize=(11, 2.3 * len(rows)), sharex=True, squeeze=False)
    styles = ({"ls": "-", "lw": 1.3, "alpha": 0.85}, {"ls": "--", "lw": 1.1, "alpha": 0.95})
    for ax, (i, label) in zip(axes[:, 0], rows):
        plants = runs[label]
        first = next(iter(plants.values()))
        K = min(len(first.index), int(days * 96))
        t_end = first.index[:K] + pd.Timedelta(minutes=15)
        ax.fill_between(t_end, first.T_low[:K], first.T_up[:K], step="pre", color="g", alpha=0.10, lw=0,
                        label="comfort band")
        ax2 = ax.twinx()
        for (plant, r), st in zip(plants.items(), styles):
            ax.plot(t_end, r.T[i, :K], color="tab:blue", label=f"T, {plant}", **st)
            ax2.step(r.index[:K], r.u[i, :K], where="post", color="tab:red", label=f"u, {plant}", **st)
        ax.set_ylabel("T [°C]")
        ax.set_ylim(min(15.5, float(np.nanmin(first.T[i, :K])) - 0.5), max(25, float(np.nanmax(first.T[i, :K])) + 0.5))
        ax2.set_ylim(0, 3)
        ax2.set_yticks([0, 0.5, 1])
        ax2.set_ylabel("u", color="tab:red")
        ax.set_title(f"{first.ids[i]} · {label}", loc="left", fontsize=10)
        ax.set_xlim(first.index[0], t_end[-1])
        h1, l1 = ax.get_legend_handles_labels()
        h2, l2 = ax2.get_legend_handles_labels()
        ax.legend(h1 + h2, l1 + l2, fontsize=7, frameon=False, loc="upper right", ncol=5)
    fig.tight_layout()
    return fig


def data_scale(table: pd.DataFrame):
    """MPC cost above the oracle [%] against the number of training windows, per configuration:
    the mean over seeds of the mean over targets, with the seeds' range as a band.

    ``table``: rows of :func:`vexcite.experiment.data_scale_evaluation` (``config``, ``seed``,
    ``train_windows``, ``target``, ``total``; the oracle's rows have ``train_windows`` 0).
    """
    oracle = table[table.train_windows == 0].groupby("target").total.mean()
    runs = table[table.train_windows > 0]
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    for i, (config, d) in enumerate(runs.groupby("config", sort=False)):
        per_seed = d.groupby(["train_windows", "seed"]).total.mean().reset_index()
        gap = per_seed.assign(gap=100 * (per_seed.total / oracle.loc[d.target.unique()].mean() - 1))
        g = gap.groupby("train_windows").gap.agg(["mean", "min", "max"])
        ax.plot(g.index, g["mean"], "o-", color=f"C{i}", label=config)
        ax.fill_between(g.index, g["min"], g["max"], color=f"C{i}", alpha=0.2, lw=0)
    ax.set_xscale("log")
    ax.axhline(0, color="k", lw=0.8)
    ax.set_xlabel("training windows (log scale)")
    ax.set_ylabel("January cost above the oracle MPC [%]")
    ax.legend(fontsize=8, frameon=False)
    fig.tight_layout()
    return fig
