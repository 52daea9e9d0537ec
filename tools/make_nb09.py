import sys
from pathlib import Path
sys.path.insert(0, str(Path(__file__).parent))
from nb import write_notebook

cells = [
("md", r"""
# 9 · Performance

How fast the pieces run on this machine, beside the paper's figures (an RTX A6000 GPU). The
simulation is measured here; training and MPC times are the ones recorded while the earlier chapters
ran, so they are exactly the runs behind the results. The `benchmarks/` scripts measure the same
things in isolation (`make bench`).
"""),
("code", r"""
import os
import time

import numpy as np
import pandas as pd
import torch
from IPython.display import Markdown, display

from vexcite import experiment as ex, plots
from vexcite.buildings import buildings_from_frame
from vexcite.control import PController, draw_standard_schedules
from vexcite.models import ARCHS
from vexcite.sim import Simulator
"""),
("params", 'profile = "quick"'),
("code", r"""
P = ex.get_profile(profile)
display(Markdown(f"**Profile `{P.name}`** — cores: {os.cpu_count()}, torch threads: {torch.get_num_threads()}, "
                 f"device: {'cuda' if torch.cuda.is_available() else 'cpu'}"))
"""),
("md", "## Simulation: the source population over two winters under P control at 90 s"),
("hide", r"""
src, _ = ex.populations(P)
b = buildings_from_frame(src)
wA, wB = ex.source_weather(P, "A"), ex.source_weather(P, "B")
frames = [wA[x.city] for x in b] + [wB[x.city] for x in b]
sched = draw_standard_schedules(len(b), np.random.default_rng(0))
sched2 = type(sched)(np.tile(sched.day_setpoint, 2), np.tile(sched.setback, 2))
t0 = time.perf_counter()
sim = Simulator(b + b, frames, "2024-12-18", "2025-03-31")
t1 = time.perf_counter()
res = sim.run(PController(sched2))
t2 = time.perf_counter()
steps = res.T.shape[1]
sim_tab = pd.DataFrame([{"buildings x winters": sim.n, "15-min steps": steps, "90-s sub-steps": steps * 10,
    "setup [s]": t1 - t0, "stepping [s]": t2 - t1, "building-steps/s (15 min)": sim.n * steps / (t2 - t1),
    "reference FMU": "~25 s for one building over two months"}])
ex.save_table(sim_tab, "ch09_simulation", P)
sim_tab.style.format(precision=2).hide(axis="index")
"""),
("md", "## Training time"),
("hide", r"""
models = ex.generalized_models(P, progress=False)
paper = ex.paper_table("timings").set_index("arch")
rows = []
for a in ARCHS:
    ms = [m for (s, aa, seed), m in models.items() if aa == a]
    ep = np.mean([np.mean([r["seconds"] for r in m.log]) for m in ms])
    rows.append({"architecture": plots.ARCH_LABELS[a], "models": len(ms),
                 "training windows per epoch": P.training.get(a).train.stride,
                 "s per epoch (this profile)": ep, "min per model": np.mean([m.seconds for m in ms]) / 60,
                 "paper: min per model (GPU, full data)": paper.loc[a, "training_minutes"]})
tt = pd.DataFrame(rows).rename(columns={"training windows per epoch": "window stride"})
ex.save_table(tt, "ch09_training", P)
tt.style.format(precision=2).hide(axis="index")
"""),
("md", "## MPC optimisation time per step"),
("hide", r"""
rows = []
for a in ARCHS:
    plan = P.mpc.get(a)
    runs = ex.neural_loops(P, a)
    r = next(iter(runs.values()))
    rows.append({"controller": f"gradient MPC, {plots.ARCH_LABELS[a]}", "iterations": plan.gradient.iterations,
                 "rows in the batch": r.extra.get("batch_rows", len(r.ids)), "s per step (whole batch)": r.seconds.mean(),
                 "s per building-step": r.seconds.mean() / r.extra.get("batch_rows", len(r.ids)),
                 "paper: s per building-step (GPU, 200 it)": paper.loc[a, "mpc_seconds_per_step_per_building"]})
for c, name in (("linear", "QP, linear model (OSQP)"), ("oracle", "QP, oracle (OSQP)"), ("pi", "PI (90 s)")):
    r = ex.closed_loop(P, c)
    rows.append({"controller": name, "iterations": np.nan, "rows in the batch": len(r.ids),
                 "s per step (whole batch)": r.seconds.mean(), "s per building-step": r.seconds.mean() / len(r.ids),
                 "paper: s per building-step (GPU, 200 it)": np.nan})
mt = pd.DataFrame(rows)
ex.save_table(mt, "ch09_mpc_time", P)
mt.style.format({"s per step (whole batch)": "{:.4f}", "s per building-step": "{:.5f}",
                 "paper: s per building-step (GPU, 200 it)": "{:.3f}", "iterations": "{:.0f}"}, na_rep="-").hide(axis="index")
"""),
("md", "## What this run shows"),
("hide", r"""
m = mt.set_index("controller")
lines = [
    f"- The batched simulator advances {sim_tab['building-steps/s (15 min)'].iloc[0]:,.0f} building-steps per second "
    f"with 90 s sub-steps; the two source winters take {sim_tab['setup [s]'].iloc[0] + sim_tab['stepping [s]'].iloc[0]:.1f} s in all.",
    f"- Gradient MPC with the MLP: {m.iloc[0]['s per building-step']:.4f} s per building-step on 2 CPU cores in a batch of "
    f"{int(m.iloc[0]['rows in the batch'])} rows (paper: 0.822 s on a GPU, one building at a time).",
    f"- The QP of the linear MPC: {1e3 * m.loc['QP, linear model (OSQP)', 's per building-step']:.2f} ms per building-step.",
]
display(Markdown("\n".join(lines)))
"""),
]
write_notebook(Path(__file__).parents[1] / "notebooks" / "09_performance.ipynb", cells)
