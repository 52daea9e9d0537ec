"""The installed package: build the wheel, install it into a fresh virtual environment outside the
repository and run a small simulation with generated weather there.

The wheel is built from a copy of the sources (so no ``build/`` folder appears in the checkout)
without build isolation (offline: the running environment's setuptools builds it). The fresh
environment reaches the running environment's third-party packages (numpy, torch, ...) through a
``.pth`` line, which adds their folder to ``sys.path`` without running that folder's own ``.pth``
files, so the checkout's editable install stays invisible; the wheel is installed with
``--no-deps``. The child runs outside the repository and must import ``vexcite`` from the new
environment and read the climate figures from the installed package data.
"""

from __future__ import annotations

import json
import os
import shutil
import site
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]

#: The child's run: two buildings, four days after a two-day warm-up, generated weather.
CHILD = r"""
import json, sys
import numpy as np
import vexcite
from vexcite.buildings import Building
from vexcite.sim import simulate
from vexcite.weather import monthly_climate, synthetic_weather
from vexcite.weather.cities import CLIMATE_DIR

A = Building(U_wall=0.25, c_wall=150, f_win=0.16, A_ground=100, city="Munich", id="A")
C = Building(U_wall=0.55, c_wall=280, f_win=0.19, A_ground=70, city="Amsterdam", id="C")
weather = {c: synthetic_weather(c, 2, 0) for c in ("Munich", "Amsterdam")}
res = simulate([A, C], weather, 0.5, "2025-01-10", "2025-01-14", warmup="2D")
print(json.dumps({
    "vexcite_file": vexcite.__file__,
    "climate_dir": str(CLIMATE_DIR),
    "monthly_T_mean_munich": monthly_climate("Munich")["T_mean_C"].tolist(),
    "T": res.T.tolist(),
    "T_out": res.T_out.tolist(),
}))
"""


def _copy_sources(dest: Path) -> Path:
    """The files a wheel is built from: pyproject.toml, README.md and src/ (no caches, no egg-info)."""
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        if (ROOT / name).exists():
            shutil.copy2(ROOT / name, dest / name)
    shutil.copytree(ROOT / "src", dest / "src",
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info"))
    return dest


def _run(cmd, **kw) -> subprocess.CompletedProcess:
    p = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)
    assert p.returncode == 0, f"{' '.join(map(str, cmd))} failed:\n{p.stdout[-3000:]}\n{p.stderr[-3000:]}"
    return p


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    src = _copy_sources(tmp_path_factory.mktemp("wheel_src"))
    out = tmp_path_factory.mktemp("wheel_out")
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--quiet",
          "-w", out, src], cwd=src)
    wheels = list(out.glob("vexcite-*.whl"))
    assert len(wheels) == 1, wheels
    return wheels[0]


@pytest.fixture(scope="module")
def venv_python(wheel, tmp_path_factory) -> Path:
    env_dir = tmp_path_factory.mktemp("venv") / "env"
    _run([sys.executable, "-m", "venv", "--without-pip", env_dir])
    py = env_dir / "bin" / "python"
    child_site = Path(_run([py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"])
                      .stdout.strip())
    # the running environment's packages, as plain sys.path entries after the new site-packages
    (child_site / "_outer_site_packages.pth").write_text("\n".join(site.getsitepackages()) + "\n")
    _run([sys.executable, "-m", "pip", "--python", py, "install", "--no-deps", "--no-index",
          "--quiet", wheel])
    return py


def test_wheel_holds_the_package_data_and_declares_its_dependencies(wheel):
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
        meta = next(n for n in names if n.endswith(".dist-info/METADATA"))
        metadata = z.read(meta).decode()
    for f in ("cities.csv", "monthly.csv", "README.md"):
        assert f"vexcite/data/climate/{f}" in names
    assert "vexcite/weather/__init__.py" in names and "vexcite/weather.py" not in names
    requires = [ln.split(":", 1)[1].strip().lower() for ln in metadata.splitlines()
                if ln.startswith("Requires-Dist:")]
    for dep in ("numpy", "pandas", "pvlib", "torch", "pyyaml", "scipy"):
        assert any(r.startswith(dep) for r in requires), (dep, requires)
    assert "License-Expression: MIT" in metadata


def test_installed_wheel_simulates_with_generated_weather(venv_python, tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env["OMP_NUM_THREADS"] = "1"
    p = _run([venv_python, "-c", CHILD], cwd=tmp_path, env=env)
    got = json.loads(p.stdout.strip().splitlines()[-1])
    env_dir = venv_python.parent.parent.resolve()
    # imported from the wheel in the new environment, not from the checkout
    vexcite_file = Path(got["vexcite_file"]).resolve()
    assert vexcite_file.is_relative_to(env_dir), vexcite_file
    assert not vexcite_file.is_relative_to(ROOT)
    # the climate figures were read from the installed package data
    climate_dir = Path(got["climate_dir"]).resolve()
    assert climate_dir.is_relative_to(env_dir) and (climate_dir / "monthly.csv").is_file()
    monthly = pd.read_csv(ROOT / "src/vexcite/data/climate/monthly.csv")
    np.testing.assert_allclose(got["monthly_T_mean_munich"],
                               monthly[monthly.city == "Munich"].sort_values("month")["T_mean_C"])
    T, T_out = np.asarray(got["T"]), np.asarray(got["T_out"])
    assert T.shape == (2, 4 * 96) and np.all(np.isfinite(T))
    # u = 0.5 in January: warm rooms, well above the outdoor air, nothing implausible
    assert np.all((T > 10.0) & (T < 40.0)), (T.min(), T.max())
    assert np.all(T.mean(axis=1) > T_out.mean(axis=1) + 5.0)
    assert np.all((T_out > -30.0) & (T_out < 20.0))
