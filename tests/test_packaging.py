"""The wheel holds everything the project needs, and works installed away from the clone.

The test builds the wheel from a copy of the source tree (so that no ``build/`` folder is
left in the clone, and no stale file in one can slip into the wheel), lists its contents,
installs it with ``pip install --target`` into a throwaway folder and runs the environment
and a DP solve from a working directory outside the clone.

Shadowing: the project's editable install puts its finder at the *end* of
``sys.meta_path``, after the path-based finder, so a folder named in ``PYTHONPATH`` is
searched first. The child processes get ``PYTHONPATH`` set to the throwaway folder alone
and report the file of every module of the three packages they imported; the test
asserts that each one lies in that folder, so a shadowed import fails instead of passing
on the clone's files.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("exms_gym", "dp_benchmark", "agents")
SOURCES = ("pyproject.toml", "README.md", "LICENSE", "configs", *PACKAGES)

# Prints the file of every loaded module of the three packages, as JSON, when it exits.
REPORT_MODULES = """
import atexit, json, sys
def _report():
    files = {k: getattr(m, "__file__", None) for k, m in list(sys.modules.items())
             if k.split(".")[0] in ("exms_gym", "dp_benchmark", "agents")}
    print("MODULES " + json.dumps(files))
atexit.register(_report)
"""


def _run(args: list[str], cwd: Path, env: dict[str, str] | None = None, timeout: float = 120):
    result = subprocess.run(
        args, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout, check=False
    )
    assert result.returncode == 0, f"{args} failed:\n{result.stdout}\n{result.stderr}"
    return result


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> tuple[Path, Path]:
    """(the tmp folder, the wheel built from a copy of the source tree)."""
    tmp = tmp_path_factory.mktemp("packaging")
    src = tmp / "src"
    src.mkdir()
    junk = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
    for name in SOURCES:
        if (ROOT / name).is_dir():
            shutil.copytree(ROOT / name, src / name, ignore=junk)
        else:
            shutil.copy2(ROOT / name, src / name)
    dist = tmp / "dist"
    _run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q"]
        + [str(src), "-w", str(dist)],
        cwd=tmp,
    )
    (wheel,) = dist.glob("exms-*.whl")
    return tmp, wheel


def test_wheel_holds_every_module_config_and_marker(built):
    _, wheel = built
    with zipfile.ZipFile(wheel) as zf:
        names = set(zf.namelist())
    modules = {
        p.relative_to(ROOT).as_posix()
        for package in PACKAGES
        for p in (ROOT / package).rglob("*.py")
        if "__pycache__" not in p.parts
    }
    assert modules - names == set(), "modules missing from the wheel (pyproject packages list)"
    for package in PACKAGES:
        assert f"{package}/py.typed" in names
    configs = {
        "exms_gym/configs/" + p.relative_to(ROOT / "configs").as_posix()
        for p in (ROOT / "configs").rglob("*.yaml")
    }
    assert configs - names == set()
    for required in (
        "exms_gym/configs/vehicle/m_atv.yaml",
        "exms_gym/configs/dp/quick.yaml",
        "exms_gym/configs/dp/paper.yaml",
        "exms_gym/configs/missions/munson.yaml",
        "exms_gym/configs/agents/aecms.yaml",
        "exms_gym/configs/agents/ppo.yaml",
        "exms_gym/data/missions/munson.csv",
        "agents/data/policies/ppo-fuel/model.zip",
    ):
        assert required in names
    assert not any(n.startswith(("configs/", "tests/")) for n in names)


def test_installed_wheel_runs_env_and_dp_solve_outside_the_clone(built):
    tmp, wheel = built
    site = tmp / "site"
    _run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(site)]
        + [str(wheel)],
        cwd=tmp,
    )
    work = tmp / "work"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env.update(PYTHONPATH=str(site), EXMS_CACHE_DIR=str(tmp / "cache"), MPLBACKEND="Agg")

    def loaded_from(stdout: str) -> dict[str, str | None]:
        line = next(x for x in stdout.splitlines() if x.startswith("MODULES "))
        return json.loads(line.removeprefix("MODULES "))

    env_check = REPORT_MODULES + (
        "import gymnasium as gym, exms_gym\n"
        "gym.make('ExergyHEV-v0').reset(seed=0)\n"
        "print('FILE ' + exms_gym.__file__)\n"
    )
    out = _run([sys.executable, "-c", env_check], cwd=work, env=env).stdout
    assert f"FILE {site / 'exms_gym' / '__init__.py'}" in out.splitlines()
    files = loaded_from(out)
    assert "exms_gym.configs" in files and "exms_gym.env" in files
    outside = {k: f for k, f in files.items() if f is None or not Path(f).is_relative_to(site)}
    assert outside == {}, "modules imported from outside the installed wheel"

    script = site / "bin" / "exms"  # the console script the wheel's entry point makes
    assert script.is_file()
    solve = REPORT_MODULES + (
        "import runpy, sys\n"
        f"sys.argv = [{str(script)!r}, 'dp', 'solve', '--mission', 'munson', '--grid', 'quick',"
        " '--out', 'D']\n"
        f"runpy.run_path({str(script)!r}, run_name='__main__')\n"
    )
    out = _run([sys.executable, "-c", solve], cwd=work, env=env, timeout=300).stdout
    files = loaded_from(out)
    assert "agents.cli" in files and "dp_benchmark.solver" in files
    outside = {k: f for k, f in files.items() if f is None or not Path(f).is_relative_to(site)}
    assert outside == {}, "modules imported from outside the installed wheel"
    summary = json.loads((work / "D" / "summary.json").read_text())
    assert summary["mission"] == "munson" and summary["grid"]["name"] == "quick"
    assert summary["fuel_kg"] > 0.0
