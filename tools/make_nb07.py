import sys
from pathlib import Path
sys.path.insert(0, str(Path(__file__).parent))
from nb import profile_cells, write_notebook

cells = [
("md", r"""
# 7 · Comparison to the benchmarks

The best generalized model (the MLP pretrained on ramp excitation) against the baselines of §3.2:
the online linear-model MPC, BuilDa's PI controller, and the best model pretrained on standard
operation (the LSTM) — plus the oracle MPC, which shows how much any of them leaves on the table.
Relative improvement $= (\text{cost}_\text{benchmark} - \text{cost}_\text{model}) / \text{cost}_\text{benchmark}$
on means over targets, with 95 % bootstrap intervals over targets.
"""),
("code", r"""
import numpy as np
import pandas as pd
import matplotlib.pyplot as plt
from IPython.display import Markdown, display

from vexcite import experiment as ex, plots
from vexcite.evaluation import bootstrap_ci, costs
"""),
*profile_cells(),
("hide", r"""
w = P.loop.weights
def per_target(r, method):
    c = costs(r.T, r.u2, r.T_low, r.T_up, w)
    return c.assign(method=method, target=r.ids).reset_index(drop=True)

mlp = ex.neural_loops(P, "mlp", schemes=["ramp"])
mlp_c = pd.concat([per_target(r, "MLP - Ramp").assign(seed=s) for (_, s), r in mlp.items()])
mlp_mean = mlp_c.groupby("target", sort=False)[["discomfort", "heating", "total"]].mean().reset_index().assign(method="MLP - Ramp")
lstm = ex.closed_loop(P, "mpc:standard:lstm:0")
base = {"Linear model": ex.closed_loop(P, "linear"), "PI controller": ex.closed_loop(P, "pi"),
        "Oracle MPC": ex.closed_loop(P, "oracle")}
per = pd.concat([mlp_mean] + [per_target(r, m) for m, r in base.items()], ignore_index=True)
lstm_c = per_target(lstm, "LSTM - Standard")
_ = ex.save_table(pd.concat([per, lstm_c]), "ch07_per_target", P)
"""),
("md", "## Table 4: average costs per method"),
("hide", r"""
paper = ex.paper_table("table4").set_index("method")
rows = []
for m, d in list(per.groupby("method", sort=False)) + [("LSTM - Standard", lstm_c)]:
    row = {"method": m, "targets": len(d), "total": d.total.mean(), "discomfort": d.discomfort.mean(),
           "heating": d.heating.mean()}
    if m in paper.index:
        row.update({"paper total": paper.loc[m, "total"], "paper discomfort": paper.loc[m, "discomfort"],
                    "paper heating": paper.loc[m, "heating"]})
    rows.append(row)
t4 = pd.DataFrame(rows)
oracle = t4.set_index("method").loc["Oracle MPC", "total"]
t4["above oracle [%]"] = 100 * (t4.total / oracle - 1)
t4.loc[t4.method == "LSTM - Standard", "above oracle [%]"] = np.nan  # other targets/period
ex.save_table(t4, "table4_benchmarks", P)
lstm_note = (f"LSTM - Standard runs under this profile's reduced protocol ({len(lstm.ids)} targets, "
             f"{len(lstm.index) / 96:.0f} days), so its row is not comparable with the others.")
display(Markdown(f"MLP - Ramp: mean over {len(mlp)} seed(s) per target. {lstm_note}"))
t4.style.format(precision=1, na_rep="-").hide(axis="index")
"""),
("md", "## Relative improvements and per-building wins"),
("hide", r"""
piv = per.pivot(index="target", columns="method", values="total")
rows = []
for bench in ("Linear model", "PI controller"):
    est, lo, hi = bootstrap_ci(piv[bench].to_numpy(), piv["MLP - Ramp"].to_numpy())
    wins = int((piv["MLP - Ramp"] < piv[bench]).sum())
    rows.append({"comparison": f"MLP - Ramp vs {bench}", "improvement [%]": 100 * est,
                 "95 % CI low": 100 * lo, "95 % CI high": 100 * hi, "MLP wins [targets]": f"{wins} of {len(piv)}"})
for m in ("MLP - Ramp", "Linear model", "PI controller"):
    est, lo, hi = bootstrap_ci(piv["Oracle MPC"].to_numpy(), piv[m].to_numpy())
    rows.append({"comparison": f"{m} vs oracle MPC", "improvement [%]": 100 * est, "95 % CI low": 100 * lo,
                 "95 % CI high": 100 * hi, "MLP wins [targets]": "-"})
sub = piv.loc[lstm.ids] if set(lstm.ids) <= set(piv.index) else None
l_est = None
if sub is not None and len(lstm.index) == len(base["PI controller"].index):
    l_est = bootstrap_ci(lstm_c.total.to_numpy(), sub["MLP - Ramp"].to_numpy())
imp = pd.DataFrame(rows)
paper_h = ex.paper_table("headline")
imp["paper [%]"] = [6.4, 36.9, np.nan, np.nan, np.nan]
ex.save_table(imp, "ch07_improvements", P)
imp.style.format(precision=1, na_rep="-").hide(axis="index")
"""),
("md", "## Fig. 6: discomfort against heating activity"),
("hide", r"""
fig = plots.discomfort_vs_heating(per, w.w0, w.w1)
ex.save_figure(fig, "fig6_discomfort_vs_heating", P)
plt.show()
"""),
("md", "## What this run shows"),
("hide", r"""
i = imp.set_index("comparison")
lin, pi_ = i.loc["MLP - Ramp vs Linear model"], i.loc["MLP - Ramp vs PI controller"]
def verdict(r, paper):
    if r["95 % CI low"] > 0:
        return f"holds (+{r['improvement [%]']:.1f} %, CI {r['95 % CI low']:.1f} to {r['95 % CI high']:.1f} %; paper +{paper} %)"
    if r["95 % CI high"] < 0:
        return f"does **not** hold: the MLP is worse ({r['improvement [%]']:.1f} %, CI {r['95 % CI low']:.1f} to {r['95 % CI high']:.1f} %; paper +{paper} %)"
    return f"is not resolved: {r['improvement [%]']:.1f} %, CI {r['95 % CI low']:.1f} to {r['95 % CI high']:.1f} % includes 0 (paper +{paper} %)"
t = t4.set_index("method")
lines = [
    f"- *MLP-ramp beats the linear MPC:* {verdict(lin, 6.4)}; wins on {lin['MLP wins [targets]']} targets (paper 25 of 32).",
    f"- *MLP-ramp beats PI:* {verdict(pi_, 36.9)}; wins on {pi_['MLP wins [targets]']} targets (paper 32 of 32).",
    f"- Distance to the oracle MPC ({t.loc['Oracle MPC', 'total']:.0f}): MLP-ramp {t.loc['MLP - Ramp', 'above oracle [%]']:+.1f} %, "
    f"linear MPC {t.loc['Linear model', 'above oracle [%]']:+.1f} %, PI {t.loc['PI controller', 'above oracle [%]']:+.1f} %. "
    "With a linear plant and a perfect forecast, an ARX model refitted daily on the target's own data is "
    "close to the oracle; a zero-shot model has no target data (SPEC §9 expected +1 % and +55 %).",
    f"- Our PI costs {t.loc['PI controller', 'total']:.0f} per target (paper 963.5), our linear MPC "
    f"{t.loc['Linear model', 'total']:.0f} (paper 648.6), our MLP-ramp {t.loc['MLP - Ramp', 'total']:.0f} (paper 607.2).",
]
display(Markdown("\n".join(lines)))
"""),
]
write_notebook(Path(__file__).parents[1] / "notebooks" / "07_benchmarks.ipynb", cells)
