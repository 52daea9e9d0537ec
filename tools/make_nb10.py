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

This chapter switches on one lever at a time, each a setting of the pipeline's existing stages
(`vexcite.experiment.Lever`), and reports every configuration on the headline's targets and period
beside the paper-faithful one, which stays unchanged:

- **causal structure**: an MLP whose weights are masked so that $\hat T_k$ depends on
  $u_0 \dots u_k$ only (MADE-style autoregressive masks); a Transformer with a causal attention mask;
  the LSTM as it is (its decoder reads the plan in order, so it is causal by construction);
- **data**, each at the paper-faithful number of training windows (so a lever changes what the model
  sees, not how long it trains): the four excitation schemes' source data mixed; the ramp scheme on
  all 450 buildings of the source grid instead of 64; both winters for training (early stopping on a
  third winter of the same sources under new signals); Gaussian noise on the inputs;
- **training**: a horizon-weighted loss (weights $e^{-k/12}$, normalised); a penalty on acausal
  sensitivity (per window a split $m$ is drawn, the plan after $m$ replaced by another window's plan,
  and the squared change of $\hat T_0 \dots \hat T_m$, which a physical model leaves unchanged, is
  added to the loss with weight 10);
- **ensembles**: the MPC optimises through the mean of the seeds' models; or, *using the spread*, it
  minimises the mean of the members' objectives (each member a scenario): by Jensen's inequality the
  comfort term then charges the plans on which the members disagree;
- **MPC side**: a trust region on the plan's horizon mean $\bar u$: the penalty
  $100\,H\,(\max(0, \ell - \bar u)^2 + \max(0, \bar u - h)^2)$ with $[\ell, h]$ the 1st-99th percentile
  of the horizon means of $u$ in the model's training windows, so the optimiser does not buy comfort
  with an energy input the model has never seen;
- **the target's own data** (the paper's future work, so not zero-shot): the paper-faithful model
  fine-tuned on the target's December of standard operation (1-24 December, validation 25-31).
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
over seeds, the discomfort split into its cold and warm sides, and the gap to the oracle with a
95 % bootstrap interval over targets. Diagnostics on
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
    per_t = d.groupby("target", sort=False)[["total", "discomfort", "too_cold", "too_warm", "heating"]].mean()
    seed_means = d.groupby("seed").total.mean()
    gap, lo, hi = bootstrap_ci(oracle.loc[per_t.index].to_numpy(), per_t.total.to_numpy())
    g = diag[diag.config == cfg]
    rows.append({"configuration": cfg, "kind": d.kind.iloc[0], "runs": d.seed.nunique(),
                 "total": per_t.total.mean(), "total sd (seeds)": seed_means.std() if len(seed_means) > 1 else np.nan,
                 "discomfort": per_t.discomfort.mean(), "too cold": per_t.too_cold.mean(),
                 "too warm": per_t.too_warm.mean(), "heating": per_t.heating.mean(),
                 "gap [%]": -100 * gap, "gap lo": -100 * hi, "gap hi": -100 * lo,
                 "acausal sensitivity": g.acausal_sensitivity.mean() if len(g) else np.nan,
                 "12-h response / plant": (g.response_12h / g.true_12h).mean() if len(g) else np.nan,
                 "15-min bias [K]": g.bias_15min.mean() if len(g) else np.nan})
tab = pd.DataFrame(rows)
ex.save_table(tab, "ch10_levers", P)
fig = plots.lever_gaps(tab)
ex.save_figure(fig, "ch10_gap_to_oracle", P)
plt.show()
tab.style.format({"total": "{:.0f}", "total sd (seeds)": "{:.0f}", "discomfort": "{:.0f}", "too cold": "{:.0f}",
                  "too warm": "{:.0f}", "heating": "{:.0f}",
                  "gap [%]": "{:+.1f}", "gap lo": "{:+.1f}", "gap hi": "{:+.1f}", "acausal sensitivity": "{:.3f}",
                  "12-h response / plant": "{:.2f}", "15-min bias [K]": "{:+.3f}"}, na_rep="-").hide(axis="index")
"""),
("md", "## What this run shows"),
("hide", r"""
zs = tab[tab.kind == "zero-shot"]
faithful = zs[zs.configuration == "MLP - Ramp (paper-faithful)"].iloc[0]
paper_row = tab[tab.kind == "paper"].iloc[0]
best = zs.loc[zs.total.idxmin()]
lin = tab[tab.configuration.str.startswith("Linear")].iloc[0]
pi = tab[tab.configuration.str.startswith("PI")].iloc[0]
ft = tab[tab.kind == "target data"]
seed_sd = paper_row["total sd (seeds)"]
def verdict(r, ref=faithful):
    diff = r.total - ref.total
    word = "lower" if diff < 0 else "higher"
    if not np.isfinite(seed_sd):
        return f"{diff:+.0f} per building ({word}; one seed in this profile: no spread to judge by)"
    sure = abs(diff) > 2 * seed_sd
    return (f"{diff:+.0f} per building ({word}; {'beyond' if sure else 'within'} twice the seed-to-seed "
            f"spread {seed_sd:.0f} of the paper-faithful MLP)")
lines = [f"- Best zero-shot configuration: **{best.configuration}**, {best.total:.0f} per building, "
         f"**{best['gap [%]']:+.1f} %** above the oracle (95 % interval {best['gap lo']:+.1f} to {best['gap hi']:+.1f} %); "
         f"in the same run the linear MPC is {lin['gap [%]']:+.1f} % and PI {pi['gap [%]']:+.1f} % above it. "
         + ("That is within the aim of 10 %" if best["gap [%]"] <= 10 else "That misses the aim of 10 %")
         + (" and within the linear MPC's 5 %." if best["gap [%]"] <= 5 else ".")
         + (f" It beats the linear MPC, which uses the target's data." if best.total < lin.total else
            f" The linear MPC, which uses the target's data, stays {best.total - lin.total:.0f} per building better.")]
same = cost[cost.config == faithful.configuration].seed.unique()
full = cost[(cost.kind == "paper") & cost.seed.isin(same)].total.mean()
lines.append(f"- The paper-faithful MLP-ramp under this chapter's optimiser settings costs {faithful.total:.0f} "
             f"(seed(s) {', '.join(map(str, same))}); the same seed(s) with chapter 4's full optimiser cost {full:.0f} "
             f"({100 * (faithful.total / full - 1):+.1f} %), and chapter 4's {paper_row['runs']} seeds average "
             f"{paper_row.total:.0f}" + (f" (seed-to-seed sd {seed_sd:.0f})." if np.isfinite(seed_sd) else "."))
lines += [f"- {r.configuration}: {verdict(r)} against the paper-faithful MLP-ramp; "
          f"acausal sensitivity {r['acausal sensitivity']:.3f} (paper-faithful {faithful['acausal sensitivity']:.3f}), "
          f"15-min bias {r['15-min bias [K]']:+.3f} K." for _, r in zs.iterrows() if r.configuration != faithful.configuration]
pairs = [("ensemble of the seeds", "ensemble, spread in the objective"),
         ("causal ensemble", "causal ensemble, spread in the objective"),
         ("causal, mixed schemes", "causal, mixed schemes: ensemble, spread in the objective"),
         ("MLP - Ramp (paper-faithful)", "trust region on the plan"),
         ("causal MLP", "causal ensemble")]
T = tab.set_index("configuration").total
for a_, b_ in pairs:
    if a_ in T and b_ in T:
        lines.append(f"- MPC side, *{a_}* → *{b_}*: {T[b_] - T[a_]:+.0f} per building.")
if len(ft):
    r = ft.iloc[0]
    lines.append(f"- With the target's own December (not zero-shot): {r.configuration} reaches {r['gap [%]']:+.1f} % "
                 f"above the oracle ({verdict(r)}).")
causal_ = zs["acausal sensitivity"] == 0
if causal_.any() and (~causal_).any():
    lines.append(f"- Structure against outcome: the {int(causal_.sum())} zero-shot configurations whose models have "
                 f"zero acausal sensitivity average {zs[causal_]['gap [%]'].mean():+.1f} % above the oracle (best "
                 f"{zs[causal_]['gap [%]'].min():+.1f} %), the {int((~causal_).sum())} others {zs[~causal_]['gap [%]'].mean():+.1f} % "
                 f"(best {zs[~causal_]['gap [%]'].min():+.1f} %). Rank correlation over the zero-shot rows of the gap with "
                 f"the acausal sensitivity: {zs['gap [%]'].corr(zs['acausal sensitivity'], method='spearman'):+.2f}; with "
                 f"the 15-min bias: {zs['gap [%]'].corr(zs['15-min bias [K]'], method='spearman'):+.2f}.")
if causal_.any() and (~causal_).any():
    share = lambda d: 100 * d["too cold"].sum() / max(d["too cold"].sum() + d["too warm"].sum(), 1e-9)  # noqa: E731
    lines.append(f"- Which side the discomfort is on: {share(zs[~causal_]):.0f} % of the acausal configurations' "
                 f"discomfort is on the cold side (the model promised warmth the building did not get), "
                 f"{share(zs[causal_]):.0f} % of the causal ones'.")
display(Markdown("\n".join(lines)))
"""),
("md", r"""
### Reading the diagnostics

This reading was written against the `quick` run; the bullets above are recomputed on every build and
are the ones to trust where the two disagree.

- **Causality matters most.** A model whose prediction for the next 15 minutes moves with heating
  planned for hours later offers the optimiser a shortcut: the gradient says that heating *later*
  warms the room *now*, so the plan defers heating, is re-optimised 15 minutes on, defers again, and
  the room runs cold. That is why the acausal configurations' discomfort sits almost entirely on the
  cold side. The masked MLP cannot represent that dependence at all; the penalty only shrinks it
  (it roughly halves the acausal sensitivity) and recovers part of the cost.
- **Mixed excitation fixes the gain.** The ramp data alternate between the extremes, so their
  12-hour horizon means stay in a narrow band around 0.5 and a long steady heating plan, which is
  what a cold January day needs, is outside them; ramp models underestimate the 12-h response to
  heating. The mixed data (standard operation, PRBS, random walks with long holds) cover such plans,
  and the mixed models' 12-h response is closest to the plant's. Mixing helps the acausal and the
  causal MLP alike, and the two levers add up. The horizon-weighted loss, which spends the model's
  capacity on the first hours (the part of the plan that is applied), also helps the acausal MLP
  markedly and lowers its acausal sensitivity.
- **The spread is information.** The members of an ensemble agree where the training data were dense
  and disagree where the optimiser extrapolates; minimising the mean of the members' objectives
  charges the plans they disagree on. Both steps help in both pairs where they can be compared:
  averaging the members' predictions, then charging their disagreement.
- **A trust region on the wrong statistic hurts.** Keeping the plan's horizon mean inside the ramp
  data's band forbids exactly the sustained full heating that cold spells need: the heating falls and
  the cold-side discomfort rises. Keeping plans near the training data is only as good as the data's
  coverage of what control needs; mixed excitation widens that coverage instead of constraining the
  plan.
- **More of the same data, noise, and the target's December do not fix a structural flaw.** The
  whole 450-building grid and both winters feed the model more ramp windows of the same kind (at the
  same number of windows) and move the cost by less than twice the seed-to-seed spread; input noise
  makes it worse. Fine-tuning on the target's December of standard operation (a schedule tracked by a P
  controller, so u follows the temperature) teaches closed-loop correlations instead of the response
  to a plan, and the acausal sensitivity grows.
"""),
("md", r"""
## Causal structure in the other architectures

The LSTM and the Transformer train and run with their (reduced, in `quick`) plans of chapters 3 and
5; the causal Transformer is the paper-faithful one with a causal attention mask (token $i$ attends
to tokens $\le i$, so the horizon token of interval $k$ sees $u_0 \dots u_k$ only). Costs are over the
Transformer plan's targets and days; the MLP rows are this chapter's January loops cut to the same
targets and days. Diagnostics on the first four targets' December windows.
"""),
("hide", r"""
arch = ex.architecture_evaluation(P)
ex.save_table(arch, "ch10_architectures", P)
at = arch.groupby("config", sort=False).agg(runs=("seed", "nunique"), targets=("targets", "first"),
                                            steps=("steps", "first"), total=("total", "mean"),
                                            discomfort=("discomfort", "mean"), heating=("heating", "mean"),
                                            acausal=("acausal_sensitivity", "mean"),
                                            response=("response_12h", "mean"), true=("true_12h", "mean"),
                                            bias=("bias_15min", "mean")).reset_index()
at["12-h response / plant"] = at.response / at.true
at = at.drop(columns=["response", "true"]).rename(columns={"config": "configuration", "acausal": "acausal sensitivity",
                                                           "bias": "15-min bias [K]"})
at.style.format({"total": "{:.1f}", "discomfort": "{:.1f}", "heating": "{:.1f}", "acausal sensitivity": "{:.3f}",
                 "12-h response / plant": "{:.2f}", "15-min bias [K]": "{:+.3f}"}).hide(axis="index")
"""),
("hide", r"""
A = at.set_index("configuration")
tf, ctf = "Transformer - Ramp (paper-faithful)", "causal Transformer"
lines = [f"- The LSTM's acausal sensitivity is {A.loc['LSTM - Ramp (as it is)', 'acausal sensitivity']:.3f}: causal by "
         f"construction, as the causal MLP and the causal Transformer ({A.loc[ctf, 'acausal sensitivity']:.3f}); the "
         f"paper-faithful Transformer's is {A.loc[tf, 'acausal sensitivity']:.3f}.",
         f"- On these {int(A.loc[tf, 'targets'])} targets and {int(A.loc[tf, 'steps']) // 96} day(s), the causal mask moves the "
         f"Transformer's MPC cost from {A.loc[tf, 'total']:.1f} to {A.loc[ctf, 'total']:.1f} per building "
         f"(the LSTM: {A.loc['LSTM - Ramp (as it is)', 'total']:.1f}); a period this short decides little, it is the "
         f"`paper` profile's full protocol that settles it."]
display(Markdown("\n".join(lines)))
"""),
]
write_notebook(Path(__file__).parents[1] / "notebooks" / "10_beyond_the_paper.ipynb", cells)
