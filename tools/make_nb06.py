import sys
from pathlib import Path
sys.path.insert(0, str(Path(__file__).parent))
from nb import profile_cells, write_notebook

cells = [
("md", r"""
# 6 · The accuracy paradox

A model that predicts well can still control badly (§3.1, Fig. 5). The standard-operation test set
(1) asks the model about the situations it was trained on — a thermostat's. The MPC-based test set
(2) asks it about the plans the optimiser actually chose, which is what control depends on. The
difference between the two MAEs, the *prediction gap*, measures how far a model leaves its comfort
zone under control.
"""),
("code", r"""
import numpy as np
import pandas as pd
import matplotlib.pyplot as plt
from IPython.display import Markdown, display

from vexcite import experiment as ex, plots
"""),
*profile_cells(),
("md", "## Fig. 5: prediction accuracy against MPC cost, per target"),
("hide", r"""
per = ex.zero_shot_evaluation(P)
per_t = per.groupby(["arch", "scheme", "target"], sort=False)[["total", "mae_standard", "mae_mpc"]].mean().reset_index()
fig = plots.accuracy_vs_cost(per_t)
ex.save_figure(fig, "fig5_accuracy_vs_cost", P)
plt.show()
"""),
("md", "## The prediction gap per model"),
("hide", r"""
gap = per_t.groupby(["arch", "scheme"], sort=False).agg(mae_standard=("mae_standard", "mean"),
      mae_mpc=("mae_mpc", "mean"), total=("total", "mean")).reset_index()
gap["gap [K]"] = gap.mae_mpc - gap.mae_standard
paper = ex.paper_table("table3").set_index(["arch", "scheme"])
gap = gap.join(paper[["mae_standard", "mae_mpc"]].rename(columns=lambda c: "paper_" + c), on=["arch", "scheme"])
gap["paper gap [K]"] = gap.paper_mae_mpc - gap.paper_mae_standard
corr = {}
for a, d in per_t.groupby("arch"):
    corr[a] = (np.corrcoef(np.log(d.mae_standard), np.log(d.total))[0, 1],
               np.corrcoef(np.log(d.mae_mpc), np.log(d.total))[0, 1])
gap["corr log-MAE(1) vs log-cost"] = gap.arch.map(lambda a: corr[a][0])
gap["corr log-MAE(2) vs log-cost"] = gap.arch.map(lambda a: corr[a][1])
ex.save_table(gap, "ch06_prediction_gap", P)
gap.assign(model=gap.arch.map(plots.ARCH_LABELS) + " – " + gap.scheme.map(plots.SCHEME_LABELS)).drop(
    columns=["arch", "scheme"]).set_index("model").style.format(precision=3)
"""),
("md", "## What this run shows"),
("hide", r"""
g = gap.set_index(["arch", "scheme"])
std_gap = g.xs("standard", level="scheme")["gap [K]"]
exc_gap = g.drop(index="standard", level="scheme")["gap [K]"]
lines = [
    f"- Prediction gap of the standard-operation models: **{std_gap.min():.2f}-{std_gap.max():.2f} K** "
    f"(paper 1.07-3.50 K); of the excitation-based models: **{exc_gap.min():.3f}-{exc_gap.max():.3f} K** "
    "(paper 0.0-0.037 K). " + ("The gap is larger for standard operation, as in the paper."
                              if std_gap.min() > exc_gap.max() else
                              "Here the gaps of the two groups overlap: the paper's clear separation does not show."),
    "- Correlation across targets between log-MAE and log-cost (per architecture): "
    + "; ".join(f"{plots.ARCH_LABELS[a]}: test set (1) {c[0]:+.2f}, test set (2) {c[1]:+.2f}" for a, c in corr.items())
    + ". The paper reports a roughly linear relation for test set (2).",
]
display(Markdown("\n".join(lines)))
"""),
]
write_notebook(Path(__file__).parents[1] / "notebooks" / "06_accuracy_paradox.ipynb", cells)
