import sys
from pathlib import Path
sys.path.insert(0, str(Path(__file__).parent))
from nb import profile_cells, write_notebook

cells = [
("md", r"""
# 11 · On the paper's own simulator

Every result of this book so far ran on the built-in simulator, a re-implementation of the paper's
building model (BuilDa's VDI 6007-1 "FourElements" RC model, §2.1) that chapter 1 holds against the
reference. This chapter closes the loop on the paper's own simulator: BuilDa's FMU, exported from
Modelica by OpenModelica and integrated by CVODE inside the FMU, becomes the plant of every
controller, beside the built-in simulator, on the same targets, the same January and the same
weather.

How it runs (`vexcite.sim.plant.FMUPlant`, `vexcite.mpc.loop.run_closed_loop(plant=...)`):

- one FMU instance per target, parameterised from the building with the formulas of §2.1 and the
  built-in model (the *BuilDa mapping*: areas, the RC chains of walls, roof, floor and interior
  mass, window properties, nominal power, air change), the FMU's own controller off, no occupants
  and closed windows (zero internal-gain and window-opening tables, the paper's setting);
- the controllers act exactly as on the built-in plant: every 15 min for the MPCs, every 90 s for
  PI and for December's standard operation; they see the FMU's air temperature;
- the weather is the **typical-year file of each target's city** that the paper used (BuilDa's
  `.mos` files). The FMU reads it itself; the controllers' measurements and perfect forecast are the
  15-min means of the same file read as the FMU reads it. This is what real weather changes against
  the rest of the book: there, targets and sources live in generated weather years (the files
  cannot ship with the book); the paper used one typical year for both source winters and for the
  targets. The models here are the profile's, trained as in chapters 3 and 10, so the generalized
  models meet weather they were not trained on, which is the zero-shot setting;
- the oracle MPC on the FMU plant predicts with the built-in model of the same building, starting
  every step from the FMU's own state (its air and capacity temperatures); its gap to the oracle on
  the built-in plant is what the re-implementation's residual error costs a perfect controller.
"""),
("code", r"""
import numpy as np
import pandas as pd
import matplotlib.pyplot as plt
from IPython.display import Markdown, display

from vexcite import builda, experiment as ex, plots
from vexcite import reference as rf
"""),
*profile_cells(),
("hide", r"""
folder = builda.builda_folder()
if folder is None:
    display(Markdown(
        "**The paper's simulator is not available to this build**, so this chapter shows nothing in "
        "place of its results. BuilDa's FMU and weather files are GPL-licensed and do not ship with "
        f"vexcite: to run this chapter, {builda.HOW_TO_GET} (e.g. `VEXCITE_BUILDA=$PWD/BuilDa make book`)."))
else:
    display(Markdown(f"Reference FMU: `{builda.FMU_PATH}` and the weather files `{builda.WEATHER_DIR}/<City>.mos` "
                     f"from the BuilDa folder named by `{builda.ENV}`."))
"""),
("md", r"""
## The mapping, held against the FMU

Before any controller: buildings that neither the source nor the target grid holds, drawn within
Table 1's ranges, run from 1 December to 1 March under ramp excitation (chapter 2) on both
simulators, from 20 °C, with the same typical-year file. The table gives the root-mean-square and
the largest difference of the indoor air temperature, over the whole run and after the December
warm-up, and the largest difference of the ten capacity temperatures at the end.
"""),
("hide", r"""
if folder is not None:
    check = rf.mapping_check(P)
    ex.save_table(check, "ch11_mapping_check", P)
    display(check.round(4))
    display(Markdown(
        f"Over {len(check)} buildings the RMSE is {check['RMSE [K]'].min():.4f}-{check['RMSE [K]'].max():.4f} K "
        f"({check['RMSE Jan-Feb [K]'].min():.4f}-{check['RMSE Jan-Feb [K]'].max():.4f} K after December); "
        f"the largest single difference is {check['max |dT| [K]'].max():.3f} K. The model equations agree "
        "exactly and the inputs are the reference's own (its irradiance chain, linear within each 15-minute "
        "interval); what is left is where the irradiance kinks within an interval (a line cannot follow it) "
        "and the FMU's one-step-late reaction to its weather table's jump at the turn of the year, where the "
        "largest single differences sit."))
"""),
("md", r"""
## Every controller on both plants

PI, the oracle MPC, the linear MPC (online ARX, fitted on the target's own data), the
paper-faithful MLP-ramp and chapter 10's best zero-shot configuration, on the profile's targets
through January (costs as in chapter 4: discomfort + heating activity per target, means over
targets). The difference is (FMU − built-in) / built-in; the ranks order the controllers by total
cost on each plant.
"""),
("hide", r"""
if folder is not None:
    cost = rf.reference_costs(P, progress=False)
    ex.save_table(cost, "ch11_per_target", P)
    cmp = rf.reference_comparison(cost)
    ex.save_table(cmp, "ch11_plants", P)
    display(cmp.round(2))
    b, f = rf.PLANT_LABELS
    worst = cmp.loc[cmp["total: difference [%]"].abs().idxmax()]
    same_order = bool((cmp[f"rank, {b}"] == cmp[f"rank, {f}"]).all())
    over = cmp[cmp["total: difference [%]"].abs() > 2]
    loops = rf.reference_loops(P, progress=False)
    gap = lambda c: float(np.abs(loops[(b, c)].T - loops[(f, c)].T).max())  # noqa: E731
    lines = [f"- Largest difference of a controller's total cost between the plants: "
             f"**{worst['total: difference [%]']:+.2f} %** ({worst['controller']}); "
             f"{len(cmp) - len(over)} of {len(cmp)} controllers within 2 %.",
             f"- Ordering of the controllers by total cost: **{'the same' if same_order else 'not the same'}** "
             "on both plants."]
    for _, r in over.iterrows():
        d_dis = r[f"discomfort, {f}"] - r[f"discomfort, {b}"]
        lines.append(f"- {r['controller']}: {r['total: difference [%]']:+.1f} % ({d_dis:+.1f} discomfort and "
                     f"{r[f'heating, {f}'] - r[f'heating, {b}']:+.1f} heating per target). Under this controller the "
                     f"two plants' indoor temperatures part by up to {gap(r['controller']):.2f} K, under the oracle "
                     f"MPC by {gap(rf.BASELINES['oracle']):.2f} K: its plans react to the plants' small difference "
                     "(its model is wrong about both, so a small change in what it measures changes what it "
                     "plans), and the cost difference is its sensitivity more than the plants' gap.")
    display(Markdown("\n".join(lines)))
"""),
("md", r"""
## Two targets on both plants

Indoor temperature (blue) and heating signal (red) of two targets in the first week of January
under the oracle MPC and chapter 10's best zero-shot configuration; solid: built-in simulator,
dashed: reference FMU.
"""),
("hide", r"""
if folder is not None:
    loops = rf.reference_loops(P, progress=False)
    show = ["Oracle MPC (true plant)", P.reference.levers[-1]]
    runs = {c: {pl: loops[(pl, c)] for pl in rf.PLANT_LABELS} for c in show}
    n_show = min(P.reference.trajectory_targets, len(next(iter(loops.values())).ids))
    fig = plots.plant_trajectories(runs, list(range(n_show)), days=7)
    ex.save_figure(fig, "ch11_trajectories", P)
    plt.show()
    dT = {c: float(np.abs(runs[c][rf.PLANT_LABELS[0]].T - runs[c][rf.PLANT_LABELS[1]].T).max()) for c in show}
    display(Markdown("Largest difference of the indoor temperature between the plants over the period: "
                     + "; ".join(f"{c}: {v:.2f} K" for c, v in dT.items()) + "."))
"""),
("md", r"""
## What this run shows

The costs above are recomputed by every build; read them with the profile's reductions in mind
(the banner at the top). Where the built-in simulator and the reference FMU agree to a few
hundredths of a kelvin, a controller that acts on measurements (PI) or on the exact model (oracle)
costs the same on both; the learned models' MPCs are where differences can grow, because their
plans react to small changes in what they measure.
"""),
]

write_notebook(Path(__file__).parents[1] / "notebooks" / "11_reference_simulator.ipynb", cells)
