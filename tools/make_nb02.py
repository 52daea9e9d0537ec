import sys
from pathlib import Path
sys.path.insert(0, str(Path(__file__).parent))
from nb import profile_cells, write_notebook

cells = [
("md", r"""
# 2 · Excitation schemes and the source data

The generalized models learn from *source* buildings. What the heating signal $u$ does in those
buildings decides what a model can learn about it. This chapter generates the paper's four source
datasets (§2.3.1) — standard operation and three excitation schemes — for the sampled source
population over two winters, shows the signals (the paper's Fig. 3), and goes one step beyond the
paper: it measures how much of the state-action space each scheme visits, which is what later
explains why a model that predicts well can still control badly.
"""),
("code", r"""
import numpy as np
import pandas as pd
import matplotlib.pyplot as plt
from IPython.display import Markdown, display

from vexcite import experiment as ex, plots
from vexcite.excitation import SCHEMES, prbs, ramp, random_walk
from vexcite.datasets import WindowDataset
"""),
*profile_cells(),
("md", r"""
## The four schemes

1. **Standard operation.** BuilDa's P controller ($u = \mathrm{clip}(1\,\mathrm{K}^{-1}(T_\mathrm{set} - T), 0, 1)$,
   90 s step) tracks a random schedule per building: a day set point from $\{20, 20.5, \dots, 24\}$ °C
   and, with probability 0.7, a night setback of 0.5-4 K from 22:00 to 06:00.
2. **PRBS.** Two maximum-length pseudo-random binary sequences from linear-feedback shift registers,
   $n = 6$ with bit length $\lambda = 20$ min and $n = 5$ with $\lambda = 210$ min (Bacher & Madsen), combined
   by XOR so that both time scales switch the heater. Bits change at multiples of $\lambda$ in continuous
   time; the heater follows at the 90 s step, so a 15-min mean can lie between 0 and 1.
3. **Ramp.** Holds at 0 or 1 for 1-8 steps, linear transitions to the other extreme over 2-16 steps.
4. **Random walk.** $u_{k+1} = \mathrm{clip}(u_k + \mathcal N(0, 0.01^2), 0, 1)$, restarted from $U[0, 1]$ every 4-96 steps.

All signals are pure functions of their length and a seeded random generator
(`vexcite.excitation`); the data are simulated for all buildings and both winters in one batch.
"""),
("hide", r"""
data = ex.source_datasets(P)
pop = ex.populations(P)[0]
n_b = data["standard"].attrs["n_buildings"]
steps = data["standard"].attrs["steps_per_series"]
display(Markdown(f"{len(data)} datasets x {n_b} sources x 2 winters x {steps} 15-min steps "
                 f"({steps / 96:.0f} days each, after a {P.dataset.warmup_days}-day warm-up) = "
                 f"{sum(len(d) for d in data.values()):,} rows."))
"""),
("md", r"""
## Fig. 3: the excitation signals

Three days of the first source building in winter A (the 90 s PRBS drawn thin, its 15-min means thick):
"""),
("hide", r"""
bid = pop.id.iloc[0]
days = 3
sig = {}
for s in SCHEMES:
    d = data[s]
    sig[s] = d[(d.id == bid) & (d.winter == "A")].u.to_numpy()[: days * 96]
# the 90 s PRBS of the same building, regenerated from its seed: it must average to the logged means
from vexcite.datasets import _rng
S = P.dataset.substeps
warm = P.dataset.warmup_days * 96 * S
fine = prbs(warm + days * 96 * S, _rng(P.dataset, "prbs", 0, 0), dt=900 / S,
            combiner=P.dataset.prbs_combiner)[warm:]
assert np.allclose(fine.reshape(-1, S).mean(axis=1), sig["prbs"]), "PRBS replay mismatch"
fig = plots.excitation_signals(sig, fine={"prbs": fine}, substeps=S)
ex.save_figure(fig, "fig3_excitation_signals", P)
plt.show()
"""),
("md", r"""
## State-action coverage (beyond the paper)

A model can only learn the effect of $u$ where the data vary $u$. Below, every 15-min sample of all
sources and both winters, binned by the heating signal and by the indoor temperature (top) or the
indoor-outdoor difference (bottom), on a log colour scale.
"""),
("hide", r"""
fig = plots.coverage_histograms(data)
ex.save_figure(fig, "ch02_coverage", P)
plt.show()
"""),
("hide", r"""
rows = []
for s, d in data.items():
    u = d.u.to_numpy()
    T = d["T"].to_numpy()
    dT = (d["T"] - d["T_out"]).to_numpy()
    hist, _ = np.histogram(u, bins=20, range=(0, 1))
    us, Ts = u.reshape(-1, steps), T.reshape(-1, steps)  # one row per building and winter
    du = np.abs(np.diff(us, axis=1)).mean()
    within_std = us.std(axis=1).mean()
    within_corr = np.nanmean([np.corrcoef(a, b)[0, 1] for a, b in zip(us, Ts)])
    rows.append({
        "scheme": plots.SCHEME_LABELS[s],
        "u range visited [%]": 100 * (hist >= 0.001 * len(u)).mean(),
        "u mean": u.mean(), "u std": u.std(), "u std within a building": within_std,
        "corr(u, T) within a building": within_corr,
        "share at u=0 or 1 [%]": 100 * (np.isclose(u, 0) | np.isclose(u, 1)).mean(),
        "mean |Δu| per step": du,
        "T std [K]": T.std(), "T 5-95 % [K]": np.percentile(T, 95) - np.percentile(T, 5),
        "T−T_out 5-95 % [K]": np.percentile(dT, 95) - np.percentile(dT, 5),
    })
coverage = pd.DataFrame(rows)
ex.save_table(coverage, "ch02_coverage", P)
display(Markdown("**Coverage per scheme.** *u range visited*: share of the 20 equal bins of [0, 1] "
                 "holding at least 0.1 % of the samples."))
coverage.style.format(precision=2).hide(axis="index")
"""),
("md", r"""
## Windows for training

A training sample is a window of $l_b + H_p = 96 + 48$ steps: the lookback
$x_{-l_b:0} = (T, T_\mathrm{out}, \dot Q_\mathrm{dir}, \dot Q_\mathrm{dif}, u)$, the known future weather and
heating signal, and the 48 future temperatures as target. `vexcite.datasets.WindowDataset` serves
them by index arithmetic over one contiguous array per building, so no window is ever copied in
advance; normalisation statistics come from the training winter only.
"""),
("hide", r"""
ds = WindowDataset(data["ramp"], "A", stride=1)
dv = WindowDataset(data["ramp"], "B", stride=1)
norm = pd.DataFrame(ds.normalization, index=["mean", "std"]).T
display(Markdown(f"Training windows (winter A, stride 1): **{len(ds):,}**; validation (winter B): "
                 f"**{len(dv):,}**. Normalisation statistics of the ramp dataset (training split):"))
norm.style.format(precision=3)
"""),
("md", "## What this run shows"),
("hide", r"""
c = coverage.set_index("scheme")
st, ex_ = c.loc["standard operation"], c.drop(index="standard operation")
lines = [
    f"- Under standard operation the P controller varies u less within each building: std "
    f"**{st['u std within a building']:.2f}** against **{ex_['u std within a building'].min():.2f}-"
    f"{ex_['u std within a building'].max():.2f}** for the excitation schemes (most of its variation is the "
    f"night setback). And u is a function of the "
    f"temperature it reacts to (within-building corr(u, T) = {st['corr(u, T) within a building']:.2f}; "
    f"excitation: {ex_['corr(u, T) within a building'].min():.2f} to "
    f"{ex_['corr(u, T) within a building'].max():.2f}), so the data barely separate the effect of u "
    "from the state that caused it.",
    f"- The excitation schemes move the indoor temperature over a much wider range (T 5-95 %: "
    f"{ex_['T 5-95 % [K]'].min():.1f}-{ex_['T 5-95 % [K]'].max():.1f} K against {st['T 5-95 % [K]']:.1f} K), "
    "so the data contain the consequences of heating decisions a thermostat never takes.",
    f"- PRBS spends {c.loc['PRBS', 'share at u=0 or 1 [%]']:.0f} % of the steps at a bound; the ramp covers "
    f"intermediate values by design ({c.loc['ramp', 'u range visited [%]']:.0f} % of the u range visited), "
    "as the paper intends.",
]
display(Markdown("\n".join(lines)))
"""),
]
write_notebook(Path(__file__).parents[1] / "notebooks" / "02_excitation_and_source_data.ipynb", cells)
