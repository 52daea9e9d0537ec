import sys
from pathlib import Path
sys.path.insert(0, str(Path(__file__).parent))
from nb import profile_cells, write_notebook

cells = [
("md", r"""
# 5 · Zero-shot MPC with the 12 generalized models

Each generalized model now controls every target it has never seen (§3.1): gradient MPC through the
frozen network, from 1 January, starting from a month of standard operation. This chapter reruns
the paper's Table 3 and Fig. 4: MPC cost, prediction accuracy on two test sets, and optimisation
time for all 12 models.

Two test sets for the 1 h-ahead MAE (SPEC §7): **(1)** the target under standard operation through
January, **(2)** the log of the MPC run with that same model; both with the actually applied future
$u$ and perfect weather.
"""),
("code", r"""
import numpy as np
import pandas as pd
import matplotlib.pyplot as plt
from IPython.display import Markdown, display

from vexcite import experiment as ex, plots
from vexcite.evaluation import costs, prediction_mae, torch_predict_fn
from vexcite.excitation import SCHEMES
from vexcite.models import ARCHS
"""),
*profile_cells(),
("hide", r"""
per = ex.zero_shot_evaluation(P)
ex.save_table(per, "ch05_per_target", P)
display(Markdown(f"{per.groupby(['arch', 'scheme', 'seed']).ngroups} closed-loop runs, "
                 f"{len(per)} (model, target) pairs."))
"""),
("md", r"""
## Table 3: costs, accuracy and optimisation time

Means over targets; with several seeds, the mean over seeds of those means and, in brackets, the
spread (min-max) over seeds. Our numbers first, the paper's (32 targets, January, GPU) beside them.
Optimisation time is the wall time of one MPC step divided by the rows of the batch it ran in
(per building, 2 CPU cores).
"""),
("hide", r"""
paper = ex.paper_table("table3").set_index(["arch", "scheme"])
g = per.groupby(["arch", "scheme", "seed"]).agg(total=("total", "mean"), discomfort=("discomfort", "mean"),
    heating=("heating", "mean"), mae_standard=("mae_standard", "mean"), mae_mpc=("mae_mpc", "mean"),
    targets=("target", "count"), days=("days", "first"), iterations=("iterations", "first"),
    s_per_building=("seconds_per_step", "first"), rows=("batch_rows", "first")).reset_index()
g["s_per_building"] = g.s_per_building / g.rows
t3 = g.groupby(["arch", "scheme"], sort=False).agg(
    seeds=("seed", "count"), total=("total", "mean"), total_min=("total", "min"), total_max=("total", "max"),
    discomfort=("discomfort", "mean"), heating=("heating", "mean"), mae_standard=("mae_standard", "mean"),
    mae_mpc=("mae_mpc", "mean"), time_per_building_s=("s_per_building", "mean"), targets=("targets", "first"),
    days=("days", "first"), iterations=("iterations", "first")).reset_index()
t3 = t3.join(paper.add_prefix("paper_"), on=["arch", "scheme"])
ex.save_table(t3, "table3_generalized_models", P)
show = pd.DataFrame({
    "model": t3.arch.map(plots.ARCH_LABELS) + " – " + t3.scheme.map(plots.SCHEME_LABELS),
    "total": [f"{a:.0f} [{b:.0f}–{c:.0f}]" if n > 1 else f"{a:.0f}" for a, b, c, n in
              zip(t3.total, t3.total_min, t3.total_max, t3.seeds)],
    "paper total": t3.paper_total.round(0), "discomfort": t3.discomfort.round(1),
    "paper disc.": t3.paper_discomfort.round(1), "heating": t3.heating.round(1), "paper heat.": t3.paper_heating.round(1),
    "MAE (1) [K]": t3.mae_standard.round(3), "paper (1)": t3.paper_mae_standard,
    "MAE (2) [K]": t3.mae_mpc.round(3), "paper (2)": t3.paper_mae_mpc,
    "time/building [s]": t3.time_per_building_s.round(4), "paper time [s]": t3.paper_optimization_time_s,
    "targets x days": t3.targets.astype(str) + " x " + t3.days.round(0).astype(int).astype(str),
    "iterations": t3.iterations, "seeds": t3.seeds})
show.style.hide(axis="index")
"""),
("md", "## Fig. 4: total MPC cost across the targets"),
("hide", r"""
per_t = per.groupby(["arch", "scheme", "target"], sort=False).total.mean().reset_index()
fig = plots.cost_boxplots(per_t, paper=ex.paper_table("table3"))
ex.save_figure(fig, "fig4_cost_boxplots", P)
plt.show()
"""),
("md", "## What this run shows"),
("hide", r"""
t = t3.set_index(["arch", "scheme"])
mlp = t.loc["mlp"]
exc = [s for s in SCHEMES if s != "standard"]
best = mlp.loc[exc, "total"].idxmin()
spread_ok = mlp.loc["standard", "total_min"] > mlp.loc[exc, "total_max"].max()
lines = [
    f"- **Excitation lowers MPC cost.** MLP pretrained on standard operation: **{mlp.loc['standard', 'total']:.0f}** "
    f"per target (paper 81198); on excitation data: "
    + ", ".join(f"{plots.SCHEME_LABELS[s]} {mlp.loc[s, 'total']:.0f}" for s in exc)
    + (" — one seed per model: no spread to judge the claim by." if mlp.seeds.max() < 2 else
       " — the seeds' ranges do not overlap, so the claim holds here." if spread_ok else
       " — the seeds' ranges overlap, so this run cannot separate them."),
    f"- Best excitation scheme for the MLP here: **{plots.SCHEME_LABELS[best]}** (paper: ramp, 607).",
    f"- The accuracy paradox: on test set (1) the standard-operation MLP has MAE {mlp.loc['standard', 'mae_standard']:.3f} K "
    f"against {mlp.loc[exc, 'mae_standard'].min():.3f}-{mlp.loc[exc, 'mae_standard'].max():.3f} K for the excitation MLPs, "
    f"but on its own MPC log (2) {mlp.loc['standard', 'mae_mpc']:.2f} K against "
    f"{mlp.loc[exc, 'mae_mpc'].min():.3f}-{mlp.loc[exc, 'mae_mpc'].max():.3f} K.",
]
for a in ("lstm", "transformer"):
    if a in t.index.get_level_values(0):
        ta = t.loc[a]
        lines.append(f"- {plots.ARCH_LABELS[a]} (reduced protocol: {int(ta.targets.iloc[0])} targets, "
                     f"{ta.days.iloc[0]:.0f} days, {int(ta.iterations.iloc[0])} iterations): standard "
                     f"{ta.loc['standard', 'total']:.0f} vs best excitation {ta.loc[exc, 'total'].min():.0f}; "
                     "costs over a shorter period are not comparable with the paper's January totals.")
display(Markdown("\n".join(lines)))
"""),
]
write_notebook(Path(__file__).parents[1] / "notebooks" / "05_zero_shot_mpc.ipynb", cells)
