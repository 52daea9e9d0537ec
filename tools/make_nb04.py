import sys
from pathlib import Path
sys.path.insert(0, str(Path(__file__).parent))
from nb import profile_cells, write_notebook

cells = [
("md", r"""
# 4 · Model predictive control and the baselines

This chapter sets up the controllers of the paper (§2.2, §2.3.3, §2.4) and runs each of them in
closed loop on all target buildings: the zero-shot neural MPC through a generalized model, the
MPC with an online linear model, BuilDa's PI controller — and, beyond the paper, an *oracle* MPC
that knows the plant exactly. Its cost is the lower bound for any model-based MPC under this
objective, so every later comparison can say how far a controller is from the best possible.
"""),
("code", r"""
import numpy as np
import pandas as pd
import matplotlib.pyplot as plt
from IPython.display import Markdown, display

from vexcite import experiment as ex, plots
from vexcite.control import COMFORT_BAND
from vexcite.evaluation import costs
"""),
*profile_cells(),
("md", r"""
## The MPC problem

At every 15-min step the controller plans the heating signal over the next $H_p = 48$ steps (12 h)
and applies only its first value (receding horizon):

$$
\min_{u_0,\dots,u_{H_p-1}\in[0,1]} \sum_{k=0}^{H_p-1}
  w_0\,\epsilon_k^2 + w_1\,u_k^2 + w_2\,(u_k - u_{k-1})^2,
\qquad
\epsilon_k = \max\!\left(0,\; T^\mathrm{low}_{k+1} - \hat T_{k+1},\; \hat T_{k+1} - T^\mathrm{up}_{k+1}\right),
$$

with $u_{-1}$ the last applied signal and $(w_0, w_1, w_2) = (1, 1, 10)$. The predictor $\hat T$ is
what distinguishes the controllers:

- **Neural MPC (zero-shot).** $\hat T = f_\theta(\mathbf x_{-l_b:0}, \mathbf d, \mathbf u)$, a generalized
  model that has never seen the target. The objective is non-convex but differentiable: 200 steps of
  Adam (step 0.05) on the physical $\mathbf u$, projected onto $[0, 1]$, keeping the best plan seen,
  warm-started from the previous plan shifted by one step. All targets form one batch.
- **Linear MPC.** $\hat T_{k+1} = b_0 + \sum_i b_i z_i$ with 6 lags of $u$, 3 of $T_\mathrm{out}$, 4 of
  each irradiance and 1 of $T$, least squares on the last 12 days, refitted every midnight. Rolled out,
  $\hat T = G\mathbf u + c$ is affine, so the problem is a convex QP (slacks $\epsilon_k \ge 0$
  explicit), solved by OSQP for all targets at once, warm-started.
- **Oracle MPC.** The plant's own discrete model, its true state and the perfect forecast:
  $\hat T = G\mathbf u + c$ exactly, the same QP.
- **PI.** BuilDa's PI controller ($K_P = 0.5$ /K, $K_I = 0.001$ /(K s), clamping anti-windup, 90 s step)
  tracking the lower comfort bound.

Before 1 January every target runs a month of standard operation on its own random schedule, so the
first lookback and the linear model's first fit see thermostat data, as in the paper.
"""),
("md", "## Table 2: the comfort band"),
("hide", r"""
t2 = pd.DataFrame([
    {"time": "Mon-Fri 06:00-18:00", "T_low [°C]": COMFORT_BAND["weekday_day"][0], "T_up [°C]": COMFORT_BAND["weekday_day"][1]},
    {"time": "Mon-Fri 18:00-06:00, Sat-Sun", "T_low [°C]": COMFORT_BAND["other"][0], "T_up [°C]": COMFORT_BAND["other"][1]},
])
ex.save_table(t2, "table2_comfort_band", P)
t2.style.hide(axis="index")
"""),
("md", r"""
## The closed loop

Each controller runs on every target of the profile from 1 January (the neural MPC uses the MLP
pretrained on ramp excitation, seed 0). Costs per building as in the paper (Table 4): discomfort
$\sum_t \epsilon_t^2$ over the 15-min instants, heating activity $\sum u^2$, total
$= w_0\,\text{discomfort} + w_1\,\text{heating}$.
"""),
("hide", r"""
names = {"pi": "PI", "linear": "linear MPC", "oracle": "oracle MPC"}
runs = {label: ex.closed_loop(P, c) for c, label in names.items()}
# the MLPs of all schemes and seeds share one MPC batch (chapter 5 reuses it); here: ramp, seed 0
runs = {"PI": runs["PI"], "linear MPC": runs["linear MPC"],
        "MLP-ramp MPC": ex.neural_loops(P, "mlp")[("ramp", P.training.mlp.seeds[0])],
        "oracle MPC": runs["oracle MPC"]}
rows = []
for label, r in runs.items():
    c = costs(r.T, r.u2, r.T_low, r.T_up, P.loop.weights)
    rows.append({"controller": label, "targets": len(r.ids), "days": len(r.index) / 96,
                 "total": c.total.mean(), "discomfort": c.discomfort.mean(), "heating": c.heating.mean(),
                 "solve time per step [s]": r.seconds.mean(),
                 "per building-step [ms]": 1e3 * r.seconds.mean() / len(r.ids), "fallbacks": r.fallbacks})
tab = pd.DataFrame(rows)
oracle = tab.set_index("controller").loc["oracle MPC", "total"]
tab["above oracle [%]"] = 100 * (tab.total / oracle - 1)
ex.save_table(tab, "ch04_closed_loop_costs", P)
display(Markdown("Mean over targets (this chapter's preview; chapter 7 compares them with the paper):"))
tab.style.format(precision=2).hide(axis="index")
"""),
("md", r"""
## Fig. 7: one target in January

Indoor temperature (blue) and heating signal (red) of the first target under each controller over
the first week, the comfort band shaded green. For the MLP and the linear model, the orange lines are
the predicted horizons of the applied plans every 2 hours: where they leave the realised trajectory,
the model was wrong about the plan it chose.
"""),
("hide", r"""
fig = plots.closed_loop_trajectories(runs, i=0, days=7, every=8, shaded=("MLP-ramp MPC", "linear MPC"))
ex.save_figure(fig, "fig7_trajectories", P)
plt.show()
"""),
("md", "## What this run shows"),
("hide", r"""
t = tab.set_index("controller")
pi = runs["PI"]
eps = np.maximum(0, np.maximum(pi.T_low - pi.T, pi.T - pi.T_up)) ** 2
t_end = pi.index + pd.Timedelta(minutes=15)
evening = np.asarray((t_end.weekday < 5) & (t_end.hour >= 18) & (t_end.hour < 21))
share = 100 * eps[:, evening].sum() / max(eps.sum(), 1e-12)
its = P.mpc.get("mlp").gradient.iterations
lines = [
    f"- The oracle MPC costs **{t.loc['oracle MPC', 'total']:.0f}** per target over the period "
    f"(discomfort {t.loc['oracle MPC', 'discomfort']:.1f}): the lower bound under this objective.",
    f"- The linear MPC is {t.loc['linear MPC', 'above oracle [%]']:+.1f} % above it, PI "
    f"{t.loc['PI', 'above oracle [%]']:+.1f} %, the zero-shot MLP-ramp MPC "
    f"{t.loc['MLP-ramp MPC', 'above oracle [%]']:+.1f} %.",
    f"- **{share:.0f} %** of the PI's discomfort ({t.loc['PI', 'discomfort']:.0f}) falls on weekdays between 18:00 and "
    "21:00, after the band steps up to [20, 21] °C: a reactive controller cannot anticipate the step, an MPC preheats for it.",
    f"- The QP solves all targets in {t.loc['linear MPC', 'per building-step [ms]']:.2f} ms per building-step; the "
    f"MLP's {its} gradient steps take {t.loc['MLP-ramp MPC', 'solve time per step [s]']:.3f} s per step for all targets together.",
]
display(Markdown("\n".join(lines)))
"""),
]
write_notebook(Path(__file__).parents[1] / "notebooks" / "04_mpc.ipynb", cells)
