"""Study: what an answer within the 15-min step can reach in an inhabited house, and whether the plant's
sampling of the occupants decides chapter 12's verdicts.

Chapter 12's households at its occupied forecast level, chapter 10's best configuration with three inner
loops under its plan (and the certainty-equivalent oracle with each):

- the default (two-sided on the plan's expected temperature, kp 1/K, deadband 0.3 K);
- *full power*: kp 100/K, the heater at full power from the sub-step the room falls 0.3 K below the
  plan. No answer within the step, a re-plan at the next sub-step included, puts in more heat sooner:
  if it makes about the default's discomfort in the steps a window opens, re-planning on events has
  nothing left to reach there;
- *none*: kp 1e-6/K with a 5 K deadband, an inner loop that does nothing. The plan alone then meets the
  windows every 90 s (the plant holds the occupants' values over each piece it integrates: 15 min under
  a held signal, 90 s under a sub-step law), so its cost against the plan alone is the sampling's.

Prints chapter 12's table of what the controllers do when a window opens, the costs and KPIs, and each
comparison with its interval, median, worst target and wins. Run (an hour on 2 cores from an empty store,
the chapter's own loops reused from its store where they are there):
``VEXCITE_ARTIFACTS=<store> .venv/bin/python studies/inhabited_inner_loops.py [--profile quick]``
"""

from __future__ import annotations

import argparse
import dataclasses

import pandas as pd

from vexcite import experiment as ex
from vexcite.evaluation import compare
from vexcite.experiment.levers import BEST_CONFIGURATION, inner_loop_words
from vexcite.experiment.profiles import DEFAULT_INNER_LOOP
from vexcite.experiment.stages import inhabited as ih
from vexcite.mpc.cascade import InnerLoop, InnerReference

FULL_POWER = InnerLoop(InnerReference.PLAN, kp=100.0, deadband=0.3)
NONE = InnerLoop(InnerReference.PLAN, kp=1e-6, deadband=5.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", default="quick")
    args = ap.parse_args()
    q = ex.get_profile(args.profile)
    p = dataclasses.replace(q, inhabited=dataclasses.replace(
        q.inhabited, levels=(), levers=(BEST_CONFIGURATION,), added_to=(BEST_CONFIGURATION,),
        inner=(DEFAULT_INNER_LOOP, FULL_POWER, NONE), observers=()))
    pd.set_option("display.width", 250)
    pd.set_option("display.max_columns", 20)
    pd.set_option("display.max_colwidth", 90)
    print(ih.airing_response(p, progress=True).round(3).to_string(index=False))
    costs = ih.inhabited_costs(p, progress=False)
    print(costs.groupby(["occupancy", "controller"], sort=False)[
        ["total", "discomfort", "heating", "tdis_Kh", "ener_kWh_m2"]].mean().round(2))
    cascade = {inner: f"{BEST_CONFIGURATION}, {inner_loop_words(inner)}" for inner in (DEFAULT_INNER_LOOP, FULL_POWER, NONE)}
    pairs = [(cascade[DEFAULT_INNER_LOOP], cascade[FULL_POWER], "full power against the default inner loop"),
             (BEST_CONFIGURATION, cascade[NONE], "the plan alone on the 90-s plant against the 15-min plant"),
             (ih.ORACLE_SAME, ih.oracle_label(NONE), "the oracle on the 90-s plant against the 15-min plant"),
             (ex.BaselineSpec("pi").label, BEST_CONFIGURATION, "the plan alone against PI")]
    for occ, g in costs.groupby("occupancy", sort=False):
        per = g.pivot_table(index="target", columns="controller", values="total")
        for bench, model, what in pairs:
            c = compare(per[bench].to_numpy(), per[model].to_numpy(), ids=per.index)
            print(f"{occ}, {what}: {100 * c.improvement:+.1f} % cheaper (95 % interval {100 * c.low:+.1f} to "
                  f"{100 * c.high:+.1f} %), median target {100 * c.median:+.1f} %, worst target {c.worst_target} at "
                  f"{100 * c.worst:+.1f} %, cheaper on {c.wins} of {c.targets} targets")


if __name__ == "__main__":
    main()
