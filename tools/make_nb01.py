import sys; sys.path.insert(0, str(__import__("pathlib").Path(__file__).parent))
from nb import profile_cells, write_notebook
cells = [
("md", r"""
# 1 · The building simulation environment

The paper runs every experiment in **BuilDa**, a Modelica single-zone building exported as an FMU.
This chapter rebuilds that simulator from its physics (VDI 6007-1 "FourElements", SPEC §2b) as a
batched linear state-space model, checks it against the reference FMU's published figures, samples
the paper's source and target populations (Table 1), generates their weather, and shows a few
January trajectories. Everything below is computed when the book is built.
"""),
("code", r"""
import time

import numpy as np
import pandas as pd
import matplotlib.pyplot as plt
from IPython.display import Markdown, display

from vexcite import experiment as ex, plots
from vexcite.buildings import SOURCE_GRID, TARGET_GRID, Building, buildings_from_frame, grid_frame
from vexcite.control import PController, comfort_band, draw_standard_schedules
from vexcite.sim import simulate, state_space
from vexcite.sim.model import N_EXO, STATES
from vexcite.weather import CITIES, city_table, lag1_autocorr, monthly_climate, synthetic_weather
"""),
*profile_cells(),
("md", r"""
## The model

Each building is a thermal network: the indoor air node, three elements with a chain of three
capacities and resistances each (exterior walls and roof to the outside, the floor to the ground at
9.85 °C), interior mass that is adiabatic at its centre, and windows without capacity. The five
indoor surfaces exchange heat with the air by convection and with each other by radiation
($G_{ij} = 5\,\min(A_i, A_j)$ W/K). Eliminating the massless nodes (surfaces and the two tiny outer
capacities) leaves 11 states $x$ and the linear model

$$
\begin{aligned}
\dot x &= A\,x + B\,w,\\
w &= \left[T_\mathrm{out},\; T_\mathrm{eq,wall},\; T_\mathrm{eq,roof},\; T_\mathrm{ground},\;
\dot Q_\mathrm{sol,S},\, \dot Q_\mathrm{sol,W},\, \dot Q_\mathrm{sol,N},\, \dot Q_\mathrm{sol,E},\; u\right],
\end{aligned}
$$

with the equivalent outdoor temperatures
$T_\mathrm{eq,wall} = T_\mathrm{out} + 0.6\, \bar I_\mathrm{facade}/25$ and
$T_\mathrm{eq,roof} = T_\mathrm{out} + 0.4\, \mathrm{GHI}/25$, transmitted solar gains from the Perez
sky model and the double-pane correction $\mathrm{CorG}(\theta)$, and the ideal heater
$\dot Q = P_\mathrm{nom}\,u$ at the air node. Over a step $\Delta t$ with inputs held, the exact
discretisation is

$$
x_{k+1} = e^{A\Delta t} x_k + \int_0^{\Delta t} e^{A s}\,\mathrm{d}s\; B\, w_k ,
$$

computed for all buildings at once from one matrix exponential of the augmented matrix
$\left[\begin{smallmatrix} A & B \\ 0 & 0 \end{smallmatrix}\right]\Delta t$ (SciPy's batched
`expm`). Controllers that act every 90 s (BuilDa's P and PI) use the same formula with
$\Delta t = 90$ s.
"""),
("md", r"""
## Check against the reference FMU (buildings A and C of SPEC §2b)

The reference figures were measured on the paper's FMU. A step response is the run with the step
minus the free-floating run, so weather cancels out.
"""),
("hide", r"""
REF = {
    "A": dict(P_nom=8416, rise=36.93, step=(2.75, 3.26, 5.55), t63=132.25),
    "C": dict(P_nom=8152, rise=30.91, step=(3.33, 3.79, 6.25), t63=79.50),
}
bA = Building(U_wall=0.25, c_wall=150, f_win=0.16, A_ground=100, city="Munich", id="A")
bC = Building(U_wall=0.55, c_wall=280, f_win=0.19, A_ground=70, city="Amsterdam", id="C")
wAC = {c: synthetic_weather(c, P.target_weather_year, P.weather_seed) for c in ("Munich", "Amsterdam")}
start, end = pd.Timestamp("2025-01-01"), pd.Timestamp("2025-02-10")
K = int((end - start) / pd.Timedelta("15min"))
free = simulate([bA, bC], wAC, np.zeros(K), start, end)
step = simulate([bA, bC], wAC, np.full(K, 0.5), start, end)
d = step.T - free.T
ss = state_space([bA, bC])
rows = []
for i, name in enumerate(("A", "C")):
    rise = -np.linalg.solve(ss.A[i], ss.B[i][:, N_EXO])[0]
    t63 = (int(np.argmax(d[i] >= 0.632 * 0.5 * rise)) + 1) * 0.25
    ours = [ss.P_nom[i], rise, d[i, 0], d[i, 3], d[i, 95], t63]
    ref = [REF[name]["P_nom"], REF[name]["rise"], *REF[name]["step"], REF[name]["t63"]]
    for q, o, r in zip(["P_nom [W]", "steady rise per unit u [K]", "step +15 min [K]",
                        "step +1 h [K]", "step +24 h [K]", "t63 [h]"], ours, ref):
        rows.append({"building": name, "quantity": q, "this simulator": o, "reference FMU": r,
                     "deviation [%]": 100 * (o - r) / r})
check = pd.DataFrame(rows)
ex.save_table(check, "ch01_reference_check", P)
check.style.format({"this simulator": "{:.2f}", "reference FMU": "{:.2f}", "deviation [%]": "{:+.2f}"}).hide(axis="index")
"""),
("code", r"""
t_h = 0.25 * np.arange(1, K + 1)
fig = plots.step_response(t_h, {"A": d[0], "C": d[1]}, REF)
ex.save_figure(fig, "ch01_step_response", P)
plt.show()
"""),
("md", r"""
## Table 1: the source and target populations

Sources are drawn without replacement from the 450-point source grid, targets from the 144-point
target grid (seeds 0 and 1). Sources and targets share no city and no wall U-value, so every target
is a building the generalized models have never seen. The window U-value is $1 + U_\mathrm{wall}$,
the roof's equals the wall's.
"""),
("hide", r"""
src, tgt = ex.populations(P)

def counts(df, col, grid):
    vc = df[col].value_counts()
    return ", ".join(f"{v:g}" if not isinstance(v, str) else v for v in grid[col]) , \
           ", ".join(f"{(v if isinstance(v, str) else format(v, 'g'))}: {vc.get(v, 0)}" for v in grid[col])

names = {"U_wall": "U_wall [W/(m²K)]", "c_wall": "c_wall [kJ/(m²K)]", "f_win": "f_win [-]",
         "A_ground": "A_ground [m²]", "city": "weather"}
rows = []
for col in SOURCE_GRID:
    s_vals, s_cnt = counts(src, col, SOURCE_GRID)
    t_vals, t_cnt = counts(tgt, col, TARGET_GRID)
    rows.append({"parameter": names[col], "sources (paper, Table 1)": s_vals,
                 f"sampled sources (n={len(src)})": s_cnt,
                 "targets (paper, Table 1)": t_vals, f"sampled targets (n={len(tgt)})": t_cnt})
table1 = pd.DataFrame(rows)
ex.save_table(table1, "table1_buildings", P)
table1.style.hide(axis="index")
"""),
("hide", r"""
summary = pd.concat({"sources": src.describe().loc[["min", "50%", "max"], ["U_wall", "c_wall", "f_win", "A_ground", "P_nom"]],
                     "targets": tgt.describe().loc[["min", "50%", "max"], ["U_wall", "c_wall", "f_win", "A_ground", "P_nom"]]})
summary.style.format("{:.3g}")
"""),
("code", r"""
fig = plots.nominal_power(src, tgt)
ex.save_figure(fig, "ch01_nominal_power", P)
plt.show()
"""),
("md", r"""
## Weather

The project generates hourly weather years for the eight cities from their typical-year climate
figures (`data/climate`): per month, daily-mean temperatures as a persistent random sequence with
the figures' mean, day-to-day spread and lag-1 autocorrelation; a diurnal cycle matching the mean
daily minimum and maximum; clear-sky irradiance (Ineichen) scaled by a random daily clearness that
reproduces the monthly global, diffuse and direct-normal means through the Erbs decomposition. The
hourly table then goes through the same reader as a real `.mos` file (Akima spline, radiation read
30 min later), so real EPW or `.mos` files can replace the generator for any city.
Below: generated years (mean over the profile's years) against the figures.
"""),
("hide", r"""
t0 = time.perf_counter()
rows = []
for city in CITIES:
    clim = monthly_climate(city)
    acc = []
    for y in range(P.weather_check_years):
        f = synthetic_weather(city, y, P.weather_seed)
        dm = f["T_out"].resample("D").mean()
        acc.append(pd.DataFrame({
            "T_gen": f.T_out.groupby(f.index.month).mean(),
            "GHI_gen": f.Q_glo.groupby(f.index.month).mean(),
            "DNI_gen": f.Q_dir.groupby(f.index.month).mean(),
            "DHI_gen": f.Q_dif.groupby(f.index.month).mean(),
            "std_gen": dm.groupby(dm.index.month).std(),
            "ac_gen": dm.groupby(dm.index.month).apply(lambda x: lag1_autocorr((x - x.mean()).to_numpy())),
        }))
    g = sum(acc) / len(acc)
    g["T_fig"], g["GHI_fig"], g["std_fig"] = clim.T_mean_C, clim.GHI_mean_Wm2, clim.T_dailymean_std_K
    g["DNI_fig"], g["DHI_fig"], g["ac_fig"] = clim.DNI_mean_Wm2, clim.DHI_mean_Wm2, clim.T_dailymean_anom_lag1_autocorr
    g["city"] = city
    g.index.name = "month"
    rows.append(g.reset_index())
cmp = pd.DataFrame(pd.concat(rows)).set_index(["city", "month"])
print(f"{len(CITIES)} cities x {P.weather_check_years} years generated in {time.perf_counter() - t0:.1f} s")
fig = plots.weather_check(cmp)
ex.save_figure(fig, "ch01_weather_check", P)
plt.show()
"""),
("hide", r"""
display(Markdown("Largest deviation over the 12 months per city (generated mean over years vs figure):"))
dev = pd.DataFrame({
    "ΔT mean [K]": (cmp.T_gen - cmp.T_fig).abs().groupby(level=0).max(),
    "Δ daily std [%]": (100 * (cmp.std_gen / cmp.std_fig - 1)).abs().groupby(level=0).max(),
    "Δ lag-1 autocorr": (cmp.ac_gen - cmp.ac_fig).abs().groupby(level=0).max(),
    "Δ GHI [%]": (100 * (cmp.GHI_gen / cmp.GHI_fig - 1)).abs().groupby(level=0).max(),
    "Δ DNI [%]": (100 * (cmp.DNI_gen / cmp.DNI_fig - 1)).abs().groupby(level=0).max(),
    "Δ DHI [%]": (100 * (cmp.DHI_gen / cmp.DHI_fig - 1)).abs().groupby(level=0).max(),
}).reindex(CITIES)
dev.loc["tolerance (tests)"] = [0.3, 15, 0.1, 5, 10, 10]
ex.save_table(dev.reset_index(names="city"), "ch01_weather_deviation", P)
dev.style.format("{:.3f}")
"""),
("md", r"""
## January trajectories

A few targets from 1 December (all states at 20 °C) to 31 January in their evaluation-year weather:
free-floating (u = 0), a constant heating signal u = 0.5, and standard operation — BuilDa's P
controller (gain 1/K, 90 s step) on each building's random schedule (day set point 20-24 °C, a night
setback 22:00-06:00 with probability 0.7). The comfort band of Table 2 is shaded for orientation.
"""),
("hide", r"""
demo = buildings_from_frame(tgt.iloc[: P.demo_buildings])
ids = [b.id for b in demo]
tw = ex.target_weather(P)
sched = draw_standard_schedules(len(demo), np.random.default_rng(P.target_seed))
start, end = pd.Timestamp("2025-01-01"), pd.Timestamp("2025-02-01")
K = int((end - start) / pd.Timedelta("15min"))
t0 = time.perf_counter()
runs = {
    "free float (u = 0)": simulate(demo, tw, np.zeros(K), start, end, warmup="31D"),
    "constant u = 0.5": simulate(demo, tw, np.full(K, 0.5), start, end, warmup="31D", warmup_control=0.5),
    "standard operation (P control, random schedule)": simulate(demo, tw, PController(sched), start, end, warmup="31D"),
}
print(f"3 runs x {len(demo)} buildings x 62 days in {time.perf_counter() - t0:.1f} s")
band = comfort_band(pd.date_range(start, end, freq="15min"))
fig = plots.trajectories(runs, ids, band=band)
ex.save_figure(fig, "ch01_january_trajectories", P)
plt.show()
"""),
("hide", r"""
jan = pd.DataFrame({label: r.T.mean(axis=1) for label, r in runs.items()}, index=ids)
jan["u"] = runs["standard operation (P control, random schedule)"].u.mean(axis=1)
info = tgt.set_index("id").loc[ids, ["U_wall", "c_wall", "f_win", "A_ground", "city", "P_nom"]]
jan.columns = ["T free float", "T u=0.5", "T P control", "u P control"]
jan = info.join(jan)
jan["day set point"] = sched.day_setpoint
jan["night setback"] = sched.setback
display(Markdown("January means per building: indoor temperature [°C] under each control, mean u, and the schedule."))
ex.save_table(jan.reset_index(names="id"), "ch01_january_means", P)
jan.style.format(precision=2)
"""),
("md", r"""
## The model as an FMU, and FMUs in the loop

The paper's simulator is an FMU; users of this project will want the reverse too, this model in
their FMI tools. `vexcite.sim.fmu.export_fmu` packs the model of one building and a weather year
into an FMI 2.0 co-simulation FMU (pythonfmu; input `u`, outputs the air and mass temperatures and
the weather, every `Building` field a parameter), and `FMUBuilding` runs any FMI 2.0 co-simulation
FMU through fmpy behind the simulator's interface, so the project's controllers drive it
unchanged. The variable mapping `BUILDA` names the reference FMU's variables
(`ctrSignalHeating`, `thermalZone.TAir` in K, `weaBus.*`) and sets its parameters from a
`Building` with the same formulas. Below, building A exported as an FMU and driven by the project's
PI controller (every 90 s, 20 °C) for the first week of January, against the built-in simulator.
"""),
("code", r"""
from vexcite.control import PIController
from vexcite.sim import Simulator
from vexcite.sim.fmu import FMUBuilding, export_fmu, fmu_variables

fmu_path = export_fmu(bA, wAC["Munich"], ex.artifact_dir(P) / "fmu" / "building_A.fmu")
variables = fmu_variables(fmu_path)
display(Markdown(f"`{fmu_path.name}`: {len(variables)} variables "
                 f"({', '.join(f'{n} {c}' for c, n in variables.causality.value_counts().items())})."))
week = ("2025-01-01", "2025-01-08")
t0 = time.perf_counter()
with FMUBuilding(fmu_path, [bA], None, *week) as fmu:
    r_fmu = fmu.run(PIController(20.0))
t_fmu = time.perf_counter() - t0
t0 = time.perf_counter()
r_sim = Simulator([bA], wAC["Munich"], *week).run(PIController(20.0))
t_sim = time.perf_counter() - t0
fig = plots.fmu_parity(r_fmu, r_sim)
ex.save_figure(fig, "ch01_fmu_parity", P)
plt.show()
parity = pd.DataFrame([{"path": "exported FMU through FMUBuilding (fmpy)", "seconds": t_fmu,
                        "mean T [°C]": r_fmu.T.mean(), "mean u": r_fmu.u.mean()},
                       {"path": "built-in Simulator", "seconds": t_sim, "mean T [°C]": r_sim.T.mean(),
                        "mean u": r_sim.u.mean()}])
fmu_dT = float(np.abs(r_fmu.T - r_sim.T).max())
ex.save_table(parity.assign(max_abs_dT_K=fmu_dT), "ch01_fmu_parity", P)
display(Markdown(f"Largest difference in indoor temperature over the week: **{fmu_dT:.1e} K**."))
parity.style.format({"seconds": "{:.2f}", "mean T [°C]": "{:.3f}", "mean u": "{:.3f}"}).hide(axis="index")
"""),
("md", "## What this run shows"),
("hide", r"""
worst = check["deviation [%]"].abs().max()
lines = [
    f"- The re-implemented BuilDa physics reproduces the reference FMU's figures for buildings A and C "
    f"(nominal power, steady rise, step response, t63) with a largest deviation of **{worst:.2f} %**.",
    f"- The weather generator reproduces the eight cities' monthly means within "
    f"**{dev.iloc[:-1, 0].max():.3f} K** (temperature) and **{dev.iloc[:-1, 3].max():.2f} %** (GHI); "
    f"direct-normal irradiance within **{dev.iloc[:-1, 4].max():.1f} %**, averaged over {P.weather_check_years} years.",
    f"- Free-floating in January the demo targets average "
    f"{jan['T free float'].min():.1f}-{jan['T free float'].max():.1f} °C; under standard operation they sit "
    f"slightly below their set points (a P controller has a steady-state offset), with mean u "
    f"{jan['u P control'].min():.2f}-{jan['u P control'].max():.2f}.",
    f"- Exported as an FMU and run through fmpy under the same PI controller, building A follows the "
    f"built-in simulator to **{fmu_dT:.1e} K** (the target: 1e-6 K).",
]
display(Markdown("\n".join(lines)))
"""),
]
write_notebook("notebooks/01_simulation_environment.ipynb", cells)
