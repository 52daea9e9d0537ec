import os

import numpy as np
import pytest

from vexcite import cli
from vexcite.buildings import Building
from vexcite.weather import synthetic_weather


@pytest.fixture(scope="session")
def bldg_A():
    """Reference building A (the book's Methods page, *The building model*)."""
    return Building(U_wall=0.25, c_wall=150, f_win=0.16, A_ground=100, city="Munich", id="A")


@pytest.fixture(scope="session")
def bldg_C():
    """Reference building C (the book's Methods page, *The building model*)."""
    return Building(U_wall=0.55, c_wall=280, f_win=0.19, A_ground=70, city="Amsterdam", id="C")


@pytest.fixture(scope="session")
def weather_AC():
    return {c: synthetic_weather(c, 2, 0) for c in ("Munich", "Amsterdam")}


@pytest.fixture
def rng():
    return np.random.default_rng(0)


def source_winters(n: int, seed: int):
    """A small source population and its two winters' weather (A: year 0, B: year 1)."""
    from vexcite.buildings import source_population

    pop = source_population(n, seed=seed)
    cities = sorted(set(pop.city))
    return (pop, {c: synthetic_weather(c, 0, 0) for c in cities},
            {c: synthetic_weather(c, 1, 0) for c in cities})


def energy_balance(sim, u):
    """Run ``sim`` under ``u`` (N, K) and account its energy [J] per building: heat in (heater and
    transmitted solar), stored (capacities times the change of the states) and lost through every
    boundary link (exact integrals of the node temperatures over each step)."""
    from vexcite.sim import discretize

    ss = sim.model
    n = sim.n
    di = discretize(ss, 900.0, integrals=True)
    x0 = sim.x.copy()
    heat_in, lost = np.zeros(n), np.zeros(n)
    for k in range(u.shape[1]):
        # interval means (with u) and the inputs' linear parts within the interval (u held)
        w = np.concatenate([sim.w_mean[:, k], u[:, k:k + 1]], axis=1)
        s = np.concatenate([sim.w_slope[:, k], np.zeros((n, 1))], axis=1)
        xi = (np.einsum("nij,nj->ni", di.Fx, sim.x) + np.einsum("nij,nj->ni", di.Fw, w)
              + np.einsum("nij,nj->ni", di.Fw1, s))  # int x dt (the linear parts integrate to 0 elsewhere)
        alg = np.einsum("nij,nj->ni", ss.K_alg, xi) + np.einsum("nij,nj->ni", ss.L_alg, w) * 900.0
        nodes_int = np.concatenate([xi, alg], axis=1)  # int T_node dt, (N, 18)
        lost += np.einsum("nib,ni->n", ss.G_bound, nodes_int) - np.einsum("nib,nb->n", ss.G_bound, w[:, :4]) * 900.0
        heat_in += 900.0 * (ss.P_nom * u[:, k] + w[:, 4:8].sum(axis=1))
        sim.step(u[:, k])
    return heat_in, (ss.C * (sim.x - x0)).sum(axis=1), lost


@pytest.fixture(scope="session")
def built(tmp_path_factory):
    """The smoke book, built once per test session (chapters executed by papermill, rendered by Jupyter
    Book) into a temporary artifact store, for the book tests and the executor test (tests/notebooks):
    ``{"html": rendered book, "src": executed sources, "artifacts": the smoke store's folder}``."""
    build = tmp_path_factory.mktemp("build")
    art = tmp_path_factory.mktemp("artifacts")
    old = os.environ.get("VEXCITE_ARTIFACTS")
    os.environ["VEXCITE_ARTIFACTS"] = str(art)
    try:
        html = cli.build_book("smoke", build_dir=build, strict=True)
    finally:
        if old is None:
            os.environ.pop("VEXCITE_ARTIFACTS", None)
        else:
            os.environ["VEXCITE_ARTIFACTS"] = old
    return {"html": html, "src": build / "smoke" / "src", "artifacts": art / "smoke"}
