import sys
from pathlib import Path
sys.path.insert(0, str(Path(__file__).parent))
from nb import profile_cells, write_notebook

cells = [
("md", r"""
# 3 · Pretraining the generalized models

Each of the four source datasets pretrains three architectures — an MLP, an LSTM and a Transformer —
giving the paper's 12 generalized models (§2.3.2, Appendix A). A model maps the lookback window of
past measurements, the weather forecast and a planned heating sequence to the indoor temperature
over the next 12 hours:

$$
\hat T_{1:H_p} = f_\theta\left(\mathbf x_{-l_b:0},\ \mathbf d_{0:H_p-1},\ \mathbf u_{0:H_p-1}\right),
\qquad l_b = 96,\ H_p = 48 .
$$

Training uses Adam on the mean squared error of the normalised horizon temperatures, validates on
the second winter after every epoch and keeps the best checkpoint. This chapter trains (or loads)
all models of the profile, shows their learning curves and accuracy, and runs the test that decides
everything later: does the model know what heating does?
"""),
("code", r"""
import numpy as np
import pandas as pd
import matplotlib.pyplot as plt
import torch
from IPython.display import Markdown, display

from vexcite import experiment as ex, plots
from vexcite.buildings import buildings_from_frame
from vexcite.datasets import WindowDataset
from vexcite.diagnostics import plant_step_response, response_test
from vexcite.excitation import SCHEMES
from vexcite.models import ARCHS, PAPER_SETTINGS
"""),
*profile_cells(),
("md", "## Appendix A: hyperparameters (as used in this run, beside the paper's)"),
("hide", r"""
rows = []
for arch in ARCHS:
    plan = P.training.get(arch)
    ps, pbs, plr = PAPER_SETTINGS[arch]
    m, t = plan.model, plan.train
    rows.append({"architecture": plots.ARCH_LABELS[arch],
                 "hidden size": f"{m.hidden} (paper {ps.hidden})",
                 "# layers": f"{m.layers} (paper {ps.layers})",
                 "lookback": f"{m.lookback} (paper 96)",
                 "batch size": f"{t.batch_size} (paper {pbs})",
                 "learning rate": f"{t.lr:g} (paper {plr:g})",
                 "# attention heads": f"{m.heads} (paper {ps.heads})" if arch == "transformer" else "-",
                 "output": m.output,
                 "window stride": t.stride, "max epochs / patience": f"{t.epochs} / {t.patience}",
                 "seeds": len(plan.seeds)})
hp = pd.DataFrame(rows)
ex.save_table(hp, "appendixA_hyperparameters", P)
hp.style.hide(axis="index")
"""),
("md", r"""
The MLP flattens all inputs; its first layer is split exactly into a part that depends on $\mathbf u$
and one that does not, so the MPC evaluates the latter once per step. The LSTM encodes the lookback
once and decodes the horizon from the weather and $\mathbf u$. The Transformer attends over
$l_b + H_p = 144$ tokens with a sinusoidal positional encoding; the unknown future temperature enters
the horizon tokens as 0 (the normalised mean) together with a flag that marks them as future, and two
dense layers decode the horizon tokens. All three predict absolute (normalised) temperatures.
"""),
("hide", r"""
models = ex.generalized_models(P)
display(Markdown(f"{len(models)} trained models "
                 f"({len(SCHEMES)} schemes x {len(ARCHS)} architectures x seeds)."))
"""),
("md", "## Learning curves"),
("hide", r"""
logs = {(s, a): m.log for (s, a, seed), m in models.items() if seed == P.training.get(a).seeds[0]}
fig = plots.learning_curves(logs)
ex.save_figure(fig, "ch03_learning_curves", P)
plt.show()
"""),
("md", r"""
## Validation accuracy and training time

Validation on winter B of the sources: the best validation loss (normalised MSE), the mean absolute
error over the horizon and 1 h ahead, in kelvin; mean ± standard deviation over seeds where there
are several. Training times are wall-clock on this machine, beside the paper's (an RTX A6000 GPU).
The MLPs of a run train together as one stacked network (`vexcite.training.train_stacked`: each
model sees exactly the initialisation, batches and Adam steps it would see alone, about 2.5 times
cheaper per model on a CPU), so their time is the group's divided by the number of MLPs.
"""),
("hide", r"""
paper_minutes = {"mlp": 17, "lstm": 5 * 60 + 25, "transformer": 51}
from vexcite.training import evaluate
data = ex.source_datasets(P, progress=False)
rows = []
for (s, a, seed), m in models.items():
    va = WindowDataset(data[s], "B", stride=P.training.get(a).train.val_stride)
    ev = evaluate(m.model, va)
    rows.append({"arch": a, "scheme": s, "seed": seed, "val_loss": m.best_val, "val_mae": ev["mae"],
                 "val_mae_1h": ev["mae_1h"], "epochs": len(m.log), "minutes": m.seconds / 60})
res = pd.DataFrame(rows)
agg = res.groupby(["arch", "scheme"], sort=False).agg(
    seeds=("seed", "count"), val_loss=("val_loss", "mean"), val_loss_sd=("val_loss", "std"),
    val_mae=("val_mae", "mean"), val_mae_sd=("val_mae", "std"), val_mae_1h=("val_mae_1h", "mean"),
    epochs=("epochs", "mean"), minutes=("minutes", "mean")).reset_index()
agg["paper training time [min]"] = agg.arch.map(paper_minutes)
ex.save_table(res, "ch03_training_per_seed", P)
ex.save_table(agg, "ch03_training_summary", P)
show = agg.assign(architecture=agg.arch.map(plots.ARCH_LABELS), scheme=agg.scheme.map(plots.SCHEME_LABELS))
show = show[["architecture", "scheme", "seeds", "val_loss", "val_loss_sd", "val_mae", "val_mae_sd",
             "val_mae_1h", "epochs", "minutes", "paper training time [min]"]]
show.style.format({"val_loss": "{:.4f}", "val_loss_sd": "{:.4f}", "val_mae": "{:.3f}", "val_mae_sd": "{:.3f}",
                   "val_mae_1h": "{:.3f}", "epochs": "{:.0f}", "minutes": "{:.1f}"}, na_rep="-").hide(axis="index")
"""),
("md", r"""
## Does the model know what heating does? The response test

Prediction accuracy on source data says little about control: a controller asks the model *what if*.
The simplest such question is the effect of heating at full power for 12 hours against not heating
at all. The plant is linear, so its true answer is the same from any state: the zero-state response
to $u = 1$. Each model answers from real lookback windows of the validation winter (8 per source
building); bars show the mean (error bars: spread over windows), black marks the plant.
"""),
("hide", r"""
pop = ex.populations(P)[0]
blds = buildings_from_frame(pop)
rows = []
for s in SCHEMES:
    va = WindowDataset(data[s], "B", stride=1)
    idx = [b * va.windows_per_series + o for b in range(len(va.ids))
           for o in np.linspace(0, va.windows_per_series - 1, 8).astype(int)]
    w = va.__getitems__(idx)
    order = [pop.id.tolist().index(i) for i in va.ids]
    true = plant_step_response([blds[order[int(b)]] for b in w["building"]])
    for (ss, a, seed), m in models.items():
        if ss != s:
            continue
        r = response_test(m.model, w["lookback"], w["future_weather"], true)
        rows.append({"arch": a, "scheme": s, "seed": seed, "predicted_12h": r["predicted_12h"],
                     "predicted_15min": r["predicted_15min"], "true_12h": r["true_12h"],
                     "true_15min": r["true_15min"], "spread": float(r["predicted"][:, -1].std())})
resp = pd.DataFrame(rows)
ex.save_table(resp, "ch03_response_test", P)
tab = resp.groupby(["arch", "scheme"], sort=False).agg(
    predicted_12h=("predicted_12h", "mean"), predicted_std=("spread", "mean"),
    true_12h=("true_12h", "mean"), predicted_15min=("predicted_15min", "mean"),
    true_15min=("true_15min", "mean")).reset_index()
fig = plots.response_bars(tab)
ex.save_figure(fig, "ch03_response_test", P)
plt.show()
tab.assign(architecture=tab.arch.map(plots.ARCH_LABELS), scheme=tab.scheme.map(plots.SCHEME_LABELS))[
    ["architecture", "scheme", "predicted_15min", "true_15min", "predicted_12h", "true_12h"]
].style.format(precision=2).hide(axis="index")
"""),
("md", "## What this run shows"),
("hide", r"""
mlp = tab[tab.arch == "mlp"].set_index("scheme")
best = agg.loc[agg.val_mae.idxmin()]
frac = mlp.predicted_12h / mlp.true_12h
lines = [
    f"- Lowest validation MAE: **{plots.ARCH_LABELS[best.arch]} on {plots.SCHEME_LABELS[best.scheme]}** "
    f"({best.val_mae:.3f} K over the horizon). Accuracy on the sources' own validation winter is not "
    "what matters for control; the response test is.",
    f"- The MLP pretrained on standard operation predicts **{mlp.loc['standard', 'predicted_12h']:+.1f} K** "
    f"for 12 h of full heating against **{mlp.loc['standard', 'true_12h']:+.1f} K** true "
    f"({100 * frac['standard']:.0f} % of it); the ramp MLP predicts {mlp.loc['ramp', 'predicted_12h']:+.1f} K "
    f"({100 * frac['ramp']:.0f} %), PRBS {100 * frac['prbs']:.0f} %, random walk {100 * frac['random_walk']:.0f} %. "
    + ("As SPEC §5's feasibility run found, excitation teaches the effect of u that standard operation hides."
       if frac["standard"] < min(frac["ramp"], frac["prbs"], frac["random_walk"])
       else "Here the standard-operation MLP is not the weakest: the paper's mechanism does not show in this run."),
    f"- Training on 2 CPU cores took {agg[agg.arch == 'mlp'].minutes.mean():.1f} min per MLP, "
    f"{agg[agg.arch == 'lstm'].minutes.mean():.1f} min per LSTM and {agg[agg.arch == 'transformer'].minutes.mean():.1f} min "
    "per Transformer under this profile's reductions (paper, full data on a GPU: 17 min, 5 h 25 min, 51 min).",
]
display(Markdown("\n".join(lines)))
"""),
]
write_notebook(Path(__file__).parents[1] / "notebooks" / "03_pretraining.ipynb", cells)
