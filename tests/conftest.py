import numpy as np
import pytest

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
