"""Benchmark: MPC step times and closed-loop run times, one run, side by side.

- seconds per MPC step for all 32 targets and per building: gradient MPC with the MLP, LSTM and
  Transformer (Appendix A sizes) at 200 iterations, and the QP (linear model), beside the paper's
  per-step times per building on a GPU (MLP 0.82 s, Transformer 1.54 s, LSTM 9.48 s). Each
  architecture runs as a batch of 3 seeds' models (as the book's closed loops run them) twice:
  *before*, the models one by one through autograd (the generic
  :class:`~vexcite.models.StackedPredictor`, the only path for the Transformer until
  :class:`~vexcite.models.StackedTransformer`), and *after*, what
  :func:`~vexcite.models.stack_models` gives now with the fastest gradient path (the MLP's
  written-out VJP; autograd through the stacked Transformer; the LSTM's own path, since a stacked
  LSTM with a written-out backward pass was measured no faster, see
  :func:`~vexcite.models.stack_models`); the time is per member;
- wall time of the closed loop of 32 targets through January under PI and under linear MPC;
- the warm-started optimiser's cost after 25, 50, 100 and 200 iterations against 200 cold
  iterations (zeros), along a closed-loop day of the ramp MLP.

Targets on 2 CPU cores: MLP < 0.15 s per step for all 32 targets (LSTM < 6 s, Transformer < 40 s);
QP < 2 ms per building-step;
PI and linear-MPC January runs < 2 min each. Neural step times do not depend on the weights, so the
LSTM and Transformer are timed with freshly initialised networks of the paper's size; the
iteration study uses the profile's trained ramp MLP (seed 0).
Figures on the development machine (2-core AMD EPYC, ``--neural-only --iterations 50``, per
member of 3, 32 targets): MLP 0.068 s before, 0.032 s after; LSTM 5.49 s and 5.37 s (the same
path); Transformer 18.0 s before, 20.0 s after (the stacked Transformer is 2.6x faster for 12
models x 2 targets, as in the quick book's rows). At 200 iterations that is about 22 s for the LSTM
and 72-80 s for the Transformer: the goals (6 s, 40 s) are not met on 2 cores; the LSTM's 48 x 3
recurrent products alone need about 9 s at this CPU's 60-90 GFLOP/s.

Run: ``.venv/bin/python benchmarks/mpc.py [--profile quick] [--neural-only] [--iterations 200]``
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import torch

from vexcite import experiment as ex
from vexcite.control import epoch_seconds
from vexcite.evaluation import costs
from vexcite.models import PAPER_SETTINGS, StackedPredictor, build_model, stack_models
from vexcite.mpc import (GradientMPC, GradientSettings, LinearMPC, LoopSettings, NeuralMPC, PIBaseline,
                         cost_numpy, horizon_band, run_closed_loop)

PAPER_PER_BUILDING = {"mlp": 0.82, "lstm": 9.48, "transformer": 1.54}
#: targets on 2 CPU cores for one MPC step of 32 targets at 200 iterations [s]
TARGET_PER_STEP = {"mlp": 0.15, "lstm": 6.0, "transformer": 40.0}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--profile", default="quick")
    ap.add_argument("--steps", type=int, default=1, help="timed MPC steps per sequence architecture (MLP: 10)")
    ap.add_argument("--iterations", type=int, default=200, help="optimiser iterations per MPC step")
    ap.add_argument("--members", type=int, default=3, help="models (seeds) in the stacked batch")
    ap.add_argument("--neural-only", action="store_true",
                    help="only the neural MPC step times (the context from a 2-day linear-MPC run)")
    a = ap.parse_args()
    _, tgt = ex.populations(a.profile)
    W = ex.target_weather(a.profile)
    print(f"device: cpu, torch threads: {torch.get_num_threads()}, cores: {os.cpu_count()}, targets: {len(tgt)}")
    # closed loops
    s = LoopSettings(end="2025-01-03") if a.neural_only else LoopSettings()
    for C in (LinearMPC,) if a.neural_only else (PIBaseline, LinearMPC):
        t = time.perf_counter()
        r = run_closed_loop(tgt, W, C(), s)
        dt = time.perf_counter() - t
        c = costs(r.T, r.u2, r.T_low, r.T_up)
        span = "December + 2 January" if a.neural_only else "December + January"
        line = f"closed loop, {r.controller:10s}, 32 targets, {span}: {dt:6.1f} s [target < 120 s]"
        if C is LinearMPC:
            per = r.seconds.mean() / len(tgt)
            line += f"; QP {per * 1e3:.2f} ms per building-step [target < 2 ms]"
        print(line + f"; mean total cost {c.total.mean():.0f}")
    # a real MPC step context: the linear run's history at 2 Jan 12:00
    hist = r.history
    k = r.k0 + 36 * 4
    lb = np.stack([hist[c][:, k - 96:k] for c in ("T", "T_out", "Q_dir", "Q_dif", "u")], axis=2)
    fw = np.stack([hist[c][:, k:k + 48] for c in ("T_out", "Q_dir", "Q_dif")], axis=2)
    lo, hi = horizon_band(epoch_seconds(hist["index"][k]), 48)
    up = hist["u"][:, k - 1]
    norm = {f: (float(np.mean(lb[..., i])), float(np.std(lb[..., i])) or 1.0)
            for i, f in enumerate(("T", "T_out", "Q_dir", "Q_dif", "u"))}
    for arch, (ms, _, _) in PAPER_SETTINGS.items():
        members = []
        for seed in range(a.members):
            torch.manual_seed(seed)
            members.append(build_model(ms, norm))
        n = a.steps if arch != "mlp" else 10
        rows = [np.concatenate([x] * a.members) for x in (lb, fw)]  # every member sees the same 32 targets
        ups = np.concatenate([up] * a.members)
        for label, predictor, gradient in (
                ("before: models one by one, autograd", StackedPredictor(members), "autograd"),
                ("after: one stacked batch, fastest path", stack_models(members), "auto")):
            mpc = GradientMPC(predictor, settings=GradientSettings(iterations=a.iterations, gradient=gradient))
            mpc.plan(*rows, lo, hi, ups, iterations=2)  # warm-up
            t = time.perf_counter()
            for _ in range(n):
                mpc.plan(*rows, lo, hi, ups)
            dt = (time.perf_counter() - t) / n / a.members
            path = "written-out VJP" if gradient == "auto" and hasattr(predictor, "predict_vjp") else "autograd"
            print(f"gradient MPC {arch:11s} {a.iterations} it, {a.members} members, {label} ({path}): "
                  f"{dt:7.3f} s per step for 32 targets per member, {dt / len(tgt):7.4f} s per building; "
                  f"paper (GPU): {PAPER_PER_BUILDING[arch]:.2f} s per building"
                  + f" [target < {TARGET_PER_STEP[arch]} s per step at 200 it]")
    if a.neural_only:
        return
    # iterations study with the trained ramp MLP
    models = ex.generalized_models(a.profile, schemes=["ramp"], archs=["mlp"], seeds=[0], progress=False)
    mlp = models[("ramp", "mlp", 0)].model
    loop = NeuralMPC(mlp, settings=GradientSettings(iterations=200), name="MLP-ramp")
    short = LoopSettings(end="2025-01-02")
    warm = GradientMPC(mlp, settings=GradientSettings(iterations=200))
    cold = GradientMPC(mlp, settings=GradientSettings(iterations=200, init="zeros"))
    r = run_closed_loop(tgt, W, loop, short)
    hist = r.history
    ratios = {25: [], 50: [], 100: [], 200: []}
    for k in range(r.k0 + 1, r.k0 + 96, 4):
        lb = np.stack([hist[c][:, k - 96:k] for c in ("T", "T_out", "Q_dir", "Q_dif", "u")], axis=2)
        fw = np.stack([hist[c][:, k:k + 48] for c in ("T_out", "Q_dir", "Q_dif")], axis=2)
        lo, hi = horizon_band(epoch_seconds(hist["index"][k]), 48)
        up = hist["u"][:, k - 1]
        # warm start: the plan of the step before, shifted (as in the closed loop)
        warm._prev = _plan_at(loop, hist, k - 1, r)
        _, iw = warm.plan(lb, fw, lo, hi, up, record=True)
        _, ic = cold.plan(lb, fw, lo, hi, up)
        for n in ratios:
            ratios[n].append(iw["curve"][n].sum() / ic["cost"].sum())
    print("warm-started cost / 200 cold iterations (mean over a closed-loop day, ramp MLP): "
          + ", ".join(f"{n} it: {np.mean(v):.3f}" for n, v in ratios.items()))


def _plan_at(loop, hist, k, r):
    """Re-solve the step before ``k`` to obtain the plan a warm start would shift."""
    lb = np.stack([hist[c][:, k - 96:k] for c in ("T", "T_out", "Q_dir", "Q_dif", "u")], axis=2)
    fw = np.stack([hist[c][:, k:k + 48] for c in ("T_out", "Q_dir", "Q_dif")], axis=2)
    lo, hi = horizon_band(epoch_seconds(hist["index"][k]), 48)
    m = GradientMPC(loop.predictor, settings=GradientSettings(iterations=200))
    plan, _ = m.plan(lb, fw, lo, hi, hist["u"][:, k - 1])
    return plan


if __name__ == "__main__":
    main()
