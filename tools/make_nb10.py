import sys
from pathlib import Path
sys.path.insert(0, str(Path(__file__).parent))
from nb import profile_cells, write_notebook

cells = [
("md", r"""
# 10 · Beyond the paper: how close can a zero-shot model get to the oracle?

The paper's promise is an MPC that needs no data from the target building. The oracle MPC, which
knows the plant exactly, bounds what any model-based MPC can reach; SPEC §9's feasibility run found
the paper-faithful ramp MLP well above it, and traced it to two flaws of the model: its predictions
move with future controls that cannot have acted yet (acausal sensitivity), and its 15-minute errors
are optimistic on the cold side, so the optimiser trusts plans the model is wrong about.

This chapter switches on one lever at a time, each a setting of the pipeline's existing stages, and
reports every configuration on the headline's targets and period beside the paper-faithful one:

- **causal structure**: an MLP whose weights are masked so that $\hat T_k$ depends on
  $u_0 \dots u_k$ only (MADE-style autoregressive masks);
- **data**: the four excitation schemes' source data mixed into one training set; Gaussian noise on
  the inputs during training;
- **training**: a horizon-weighted loss (weights $e^{-k/12}$, normalised);
- **ensembles**: the MPC optimises through the mean of the seeds' models;
- **the target's own data** (the paper's future work, so not zero-shot): each seed's model
  fine-tuned on the target's December of standard operation (1-24 December, validation 25-31).

Not built yet (listed so that nobody mistakes their absence for a result): more source buildings
(the whole 450-point grid), training on both winters, a penalty on acausal sensitivity, the
ensemble's spread in the objective, and an MPC-side trust region.
"""),
("code", r"""
import numpy as np
import pandas as pd
import matplotlib.pyplot as plt
from IPython.display import Markdown, display

from vexcite import experiment as ex, plots
from vexcite.evaluation import bootstrap_ci
"""),
*profile_cells(),
("md", r"""
## Costs, gap to the oracle and diagnostics

Per configuration: the January cost per target averaged over the seeds (each seed's model runs its
own closed loop; an ensemble is one loop), its mean over the targets and the spread of that mean
over seeds, and the gap to the oracle with a 95 % bootstrap interval over targets. Diagnostics on
the targets' December windows: the mean summed acausal sensitivity $|\partial \hat T_k / \partial u_j|$,
$j > k$ (zero for a physical model), the predicted 12-h response to full heating against the plant's,
and the mean 15-min-ahead bias on the configuration's own MPC log (negative: the model expects the
building colder than it turns out).
"""),
("hide", r"""
cost, diag = ex.beyond_evaluation(P)
ex.save_table(cost, "ch10_per_target", P)
oracle = cost[cost.config == "Oracle MPC (true plant)"].set_index("target")["total"]
rows = []
for cfg, d in cost.groupby("config", sort=False):
    per_t = d.groupby("target", sort=False)[["total", "discomfort", "heating"]].mean()
    seed_means = d.groupby("seed").total.mean()
    gap, lo, hi = bootstrap_ci(oracle.loc[per_t.index].to_numpy(), per_t.total.to_numpy())
    g = diag[diag.config == cfg]
    rows.append({"configuration": cfg, "kind": d.kind.iloc[0], "runs": d.seed.nunique(),
                 "total": per_t.total.mean(), "total sd (seeds)": seed_means.std() if len(seed_means) > 1 else np.nan,
                 "discomfort": per_t.discomfort.mean(), "heating": per_t.heating.mean(),
                 "gap [%]": -100 * gap, "gap lo": -100 * hi, "gap hi": -100 * lo,
                 "acausal sensitivity": g.acausal_sensitivity.mean() if len(g) else np.nan,
                 "12-h response / plant": (g.response_12h / g.true_12h).mean() if len(g) else np.nan,
                 "15-min bias [K]": g.bias_15min.mean() if len(g) else np.nan})
tab = pd.DataFrame(rows)
ex.save_table(tab, "ch10_levers", P)
fig = plots.lever_gaps(tab)
ex.save_figure(fig, "ch10_gap_to_oracle", P)
plt.show()
tab.style.format({"total": "{:.0f}", "total sd (seeds)": "{:.0f}", "discomfort": "{:.0f}", "heating": "{:.0f}",
                  "gap [%]": "{:+.1f}", "gap lo": "{:+.1f}", "gap hi": "{:+.1f}", "acausal sensitivity": "{:.3f}",
                  "12-h response / plant": "{:.2f}", "15-min bias [K]": "{:+.3f}"}, na_rep="-").hide(axis="index")
"""),
("md", "## What this run shows"),
("hide", r"""
zs = tab[tab.kind == "zero-shot"]
faithful = zs.iloc[0]
best = zs.loc[zs.total.idxmin()]
lin = tab[tab.configuration.str.startswith("Linear")].iloc[0]
pi = tab[tab.configuration.str.startswith("PI")].iloc[0]
ft = tab[tab.kind == "target data"]
sd = faithful["total sd (seeds)"]
def verdict(r):
    diff = r.total - faithful.total
    spread = max([x for x in (sd, r["total sd (seeds)"]) if np.isfinite(x)], default=np.nan)
    if not np.isfinite(spread):
        return f"{diff:+.0f} per building (one run each: no spread to judge by)"
    word = "lower" if diff < 0 else "higher"
    sure = abs(diff) > 2 * spread
    return f"{diff:+.0f} per building ({word}; {'beyond' if sure else 'within'} twice the seed spread of {spread:.0f})"
lines = [f"- Best zero-shot configuration: **{best.configuration}**, {best.total:.0f} per building, "
         f"**{best['gap [%]']:+.1f} %** above the oracle (95 % interval {best['gap lo']:+.1f} to {best['gap hi']:+.1f} %); "
         f"in the same run the linear MPC is {lin['gap [%]']:+.1f} % and PI {pi['gap [%]']:+.1f} % above it. "
         + ("That is within the aim of 10 %." if best["gap [%]"] <= 10 else "That misses the aim of 10 %.")]
lines += [f"- {r.configuration}: {verdict(r)} against the paper-faithful MLP-ramp under the same optimiser settings; "
          f"acausal sensitivity {r['acausal sensitivity']:.3f} (paper-faithful {faithful['acausal sensitivity']:.3f}), "
          f"15-min bias {r['15-min bias [K]']:+.3f} K." for _, r in zs.iloc[1:].iterrows()]
if len(ft):
    r = ft.iloc[0]
    lines.append(f"- With the target's own December (not zero-shot): {r.configuration} reaches {r['gap [%]']:+.1f} % "
                 f"above the oracle ({verdict(r)}).")
display(Markdown("\n".join(lines)))
"""),
]
write_notebook(Path(__file__).parents[1] / "notebooks" / "10_beyond_the_paper.ipynb", cells)
