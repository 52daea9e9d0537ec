import sys
from pathlib import Path
sys.path.insert(0, str(Path(__file__).parent))
from nb import profile_cells, write_notebook

cells = [
("md", r"""
# 8 · Appendix: weights, buildings, the linear model, ten weeks

The paper's appendices B-E, rerun: the robustness of the comparison to the cost weights, the cost of
every target building, the prediction accuracy of the online linear model, and a ten-week run.
"""),
("code", r"""
import numpy as np
import pandas as pd
import matplotlib.pyplot as plt
from IPython.display import Markdown, display

from vexcite import experiment as ex, plots
from vexcite.evaluation import costs, prediction_mae
from vexcite.models.linear import arx_predict_fn
"""),
*profile_cells(),
("md", r"""
## Appendix B: cost-function weights

$w_0$ and $w_1$ vary, $w_2 = 10$ stays. Median and interquartile range over the targets of the total
cost and of the normalised cost (total / max($w_0$, $w_1$)), each under its run's own weights.
"""),
("hide", r"""
sw = ex.weight_sweep(P)
rows = []
for (w0, w1), d in sw.groupby(["w0", "w1"], sort=False):
    r = {"w0": w0, "w1": w1}
    for m, dm in d.groupby("method", sort=False):
        for metric in ("total", "normalized"):
            q = dm[metric].quantile([0.25, 0.5, 0.75]).to_numpy()
            r[f"{m}: {metric} median"] = q[1]
            r[f"{m}: {metric} IQR"] = f"[{q[0]:.1f}, {q[2]:.1f}]"
    rows.append(r)
tb = pd.DataFrame(rows)
pb = ex.paper_table("appendixB")
pt = pb[pb.metric == "total"].set_index(["w0", "w1"])
tb["paper MLP total median"] = [pt.loc[(w0, w1), "mlp_ramp_median"] if (w0, w1) in pt.index else np.nan for w0, w1 in zip(tb.w0, tb.w1)]
tb["paper linear total median"] = [pt.loc[(w0, w1), "linear_median"] if (w0, w1) in pt.index else np.nan for w0, w1 in zip(tb.w0, tb.w1)]
ex.save_table(tb, "appendixB_weights", P)
period = P.appendix.sweep_end or P.loop.end
display(Markdown(f"Period: {P.loop.start} to {period} (exclusive)."))
tb.style.format(precision=1).hide(axis="index")
"""),
("md", "## Appendix C: per-building costs"),
("hide", r"""
_, tgt = ex.populations(P)
mlp = ex.neural_loops(P, "mlp", schemes=["ramp"])
mlp_tot = np.mean([costs(r.T, r.u2, r.T_low, r.T_up, P.loop.weights).total.to_numpy() for r in mlp.values()], axis=0)
lin = ex.closed_loop(P, "linear"); pi = ex.closed_loop(P, "pi")
lstm = ex.closed_loop(P, "mpc:standard:lstm:0")
tc = tgt[["id", "U_wall", "c_wall", "A_ground", "city", "f_win"]].copy()
tc["night setback [K]"] = lin.history["schedule"].setback
tc["MLP - Ramp"] = mlp_tot
tc["Linear model"] = costs(lin.T, lin.u2, lin.T_low, lin.T_up, P.loop.weights).total.to_numpy()
tc["PI controller"] = costs(pi.T, pi.u2, pi.T_low, pi.T_up, P.loop.weights).total.to_numpy()
ls = costs(lstm.T, lstm.u2, lstm.T_low, lstm.T_up, P.loop.weights).total
tc["LSTM - Standard"] = pd.Series(ls.to_numpy(), index=lstm.ids).reindex(tc.id).to_numpy()
tc["best"] = tc[["MLP - Ramp", "Linear model", "PI controller"]].idxmin(axis=1)
pc = ex.paper_table("appendixC")
key = ["U_wall", "c_wall", "A_ground", "city", "f_win"]
uniq = pc.groupby(key).filter(lambda g: len(g) == 1).set_index(key)
tc["paper MLP (same building)"] = [uniq.loc[tuple(r), "mlp_ramp"] if tuple(r) in uniq.index else np.nan
                                   for r in tc[key].itertuples(index=False)]
ex.save_table(tc, "appendixC_buildings", P)
wins = (tc["MLP - Ramp"] < tc["Linear model"]).sum()
display(Markdown(f"MLP - Ramp (mean over {len(mlp)} seed(s)) has the lowest cost of the three on "
                 f"**{(tc.best == 'MLP - Ramp').sum()}** of {len(tc)} targets and beats the linear MPC on "
                 f"**{wins}** (paper: 25 of 32). LSTM - Standard ran on {len(lstm.ids)} targets only under this profile."))
tc.style.format(precision=1, na_rep="-").hide(axis="index")
"""),
("md", r"""
## Appendix D: prediction accuracy of the linear model

The linear model after its first online fit (on the last 12 days of December only), tested on
January: on the standard-operation run (1) and on the log of the linear MPC (2), beside the MLP-ramp
and the LSTM-standard.
"""),
("hide", r"""
std = ex.closed_loop(P, "standard")
th0 = lin.extra["thetas"][min(lin.extra["thetas"])]
K = len(lin.index)
f = arx_predict_fn(th0)
m1 = prediction_mae(f, std.history, std.k0, std.k0 + K)
m2 = prediction_mae(f, lin.history, lin.k0, lin.k0 + K)
zs = ex.zero_shot_evaluation(P)
rows = [{"model": "Linear model", "target": i, "mae_standard": a, "mae_mpc": b} for i, a, b in zip(lin.ids, m1, m2)]
for name, (a, s) in {"MLP - Ramp": ("mlp", "ramp"), "LSTM - Standard": ("lstm", "standard")}.items():
    d = zs[(zs.arch == a) & (zs.scheme == s)].groupby("target")[["mae_standard", "mae_mpc"]].mean().reset_index()
    rows += [{"model": name, **r} for r in d.to_dict("records")]
md = pd.DataFrame(rows)
ex.save_table(md, "appendixD_linear_mae", P)
fig = plots.mae_bars(md)
ex.save_figure(fig, "appendixD_mae", P)
plt.show()
summary = md.groupby("model", sort=False)[["mae_standard", "mae_mpc"]].mean()
summary["gap [K]"] = summary.mae_mpc - summary.mae_standard
summary = summary.join(ex.paper_table("appendixD").set_index("model").add_prefix("paper "))
summary.style.format(precision=3, na_rep="-")
"""),
("md", "## Appendix E: ten weeks"),
("hide", r"""
tw = ex.ten_weeks(P)
rows = []
for m, r in tw.items():
    n_w = len(r.index) // 672
    for wk in range(n_w):
        sl = slice(wk * 672, (wk + 1) * 672)
        c = costs(r.T[:, sl], r.u2[:, sl], r.T_low[sl], r.T_up[sl], P.loop.weights)
        rows.append({"method": m, "week": wk + 1, "total": c.total.mean(), "discomfort": c.discomfort.mean(),
                     "heating": c.heating.mean()})
weekly = pd.DataFrame(rows)
ex.save_table(weekly, "appendixE_weekly", P)
fig = plots.weekly_costs(weekly)
ex.save_figure(fig, "appendixE_weekly", P)
plt.show()
wide = weekly.pivot(index="week", columns="method", values="total")
wide.style.format(precision=1)
"""),
("md", "## What this run shows"),
("hide", r"""
b = tb.set_index(["w0", "w1"])
mlp_better = sum(b.loc[k, "MLP - Ramp: total median"] < b.loc[k, "Linear model: total median"] for k in b.index)
wide_best = (wide.idxmin(axis=1) == "MLP - Ramp").sum()
lines = [
    f"- Weight sweep: the MLP-ramp has the lower median total cost for **{mlp_better} of {len(b)}** weight pairs "
    "(paper: all 5).",
    f"- Per building: MLP-ramp beats the linear MPC on {wins} of {len(tc)} targets (paper 25 of 32).",
    f"- The linear model's first fit has MAE {m1.mean():.3f} K on (1) and {m2.mean():.3f} K on (2) "
    "(paper: 0.10 and 0.66 K).",
    f"- Ten weeks: the MLP-ramp is the cheapest method in {wide_best} of {len(wide)} weeks (paper: every week).",
]
display(Markdown("\n".join(lines)))
"""),
]
write_notebook(Path(__file__).parents[1] / "notebooks" / "08_appendix.ipynb", cells)
