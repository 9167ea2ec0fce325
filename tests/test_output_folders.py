"""No result lost, none mixed: output folders checked before any work, results keyed by
the content of their inputs, explicit limits, and the command line end to end."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from agents.cli import app


def _cycle(path, speed: float = 4.0, n: int = 12):
    t = np.arange(n + 1.0)
    pd.DataFrame({"time_s": t, "speed_mps": np.minimum(0.5 * t, speed), "grade": 0.01}).to_csv(
        path, index=False
    )
    return path


def _run(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


def test_compare_keys_by_content_not_path(tmp_path):
    """An edited cycle under the same path is not "already solved": its folder is refused
    until --overwrite, which solves it again; an unchanged rerun skips all three."""
    cyc, out = _cycle(tmp_path / "c.csv"), tmp_path / "D"
    args = ["dp", "compare", "--cycle", cyc, "--out", out, "--no-progress"]
    first = _run(*args)
    assert first.exit_code == 0, first.output
    assert "| solve time [s] |" in first.output and "| fuel [kg] |" in first.output
    fuel = json.loads((out / "fuel" / "summary.json").read_text())["fuel_kg"]
    _cycle(cyc, speed=8.0)  # the speeds doubled, the same file name
    stale = _run(*args)
    assert stale.exit_code == 2 and "already solved" not in stale.output
    assert "--overwrite" in stale.stderr and "(--out)" in stale.stderr
    again = _run(*args, "--overwrite")
    assert again.exit_code == 0 and "already solved" not in again.output, again.output
    assert json.loads((out / "fuel" / "summary.json").read_text())["fuel_kg"] > fuel
    same = _run(*args)
    assert same.exit_code == 0 and same.output.count("already solved, skipped") == 3


def test_solve_overwrite_empties_the_folder_first(tmp_path):
    out = tmp_path / "S"
    out.mkdir()
    (out / "old.txt").write_text("from another run")
    args = ["dp", "solve", "--cycle", _cycle(tmp_path / "c.csv"), "--out", out, "--no-progress"]
    refused = _run(*args)
    assert refused.exit_code == 2 and (out / "old.txt").is_file()
    done = _run(*args, "--overwrite")
    assert done.exit_code == 0, done.output
    assert not (out / "old.txt").exists() and (out / "summary.json").is_file()


def test_a_second_evaluation_never_mixes_with_the_first(tmp_path):
    cyc, out = _cycle(tmp_path / "c.csv"), tmp_path / "E"
    base = ["evaluate", "--cycle", cyc, "--objectives", "fuel", "--out", out]
    assert _run(*base, "--policies", "thermostat").exit_code == 0
    second = _run(*base, "--policies", "power_follower")
    assert second.exit_code == 2 and "not empty" in second.stderr
    assert list(pd.read_csv(out / "results.csv")["policy"]) == ["thermostat"]
    third = _run(*base, "--policies", "power_follower", "--overwrite")
    assert third.exit_code == 0, third.output
    assert list(pd.read_csv(out / "results.csv")["policy"]) == ["power_follower"]
    with np.load(out / "trajectories" / "c_fuel.npz") as z:
        assert {k.split("__")[0] for k in z.files} == {"power_follower"}


def test_overwrite_never_empties_the_working_directory(tmp_path, monkeypatch):
    from agents.inputs import InputError, prepare_out_dir

    (tmp_path / "keep.txt").write_text("mine")
    monkeypatch.chdir(tmp_path)
    with pytest.raises(InputError, match="refusing to empty"):
        prepare_out_dir(tmp_path, overwrite=True)
    assert (tmp_path / "keep.txt").is_file()


def test_the_cycle_row_limit_is_explicit_and_configurable(tmp_path, monkeypatch):
    from exms_gym.missions import MissionError, load_mission
    from exms_gym.missions.cycles import MAX_CYCLE_ROWS, read_cycle_csv

    cyc = _cycle(tmp_path / "c.csv")  # 13 rows at 1 s
    assert MAX_CYCLE_ROWS == 10**6 and load_mission(cyc).n_steps == 12
    with pytest.raises(MissionError, match=r"row 11: the cycle has more than 10 rows"):
        read_cycle_csv(cyc, max_rows=10)
    monkeypatch.setenv("EXMS_MAX_CYCLE_ROWS", "10")
    with pytest.raises(MissionError, match="EXMS_MAX_CYCLE_ROWS"):
        load_mission(cyc)
    sparse = tmp_path / "sparse.csv"
    sparse.write_text("time_s,speed_mps\n0,0\n5,1\n10,1\n15,1\n20,0\n")
    with pytest.raises(MissionError, match=r"row 3, column 'time_s': .* 21 rows"):
        load_mission(sparse)
    monkeypatch.setenv("EXMS_MAX_CYCLE_ROWS", "lots")
    with pytest.raises(MissionError, match="whole number"):
        load_mission(cyc)


def test_an_edited_vehicle_file_is_read_again(tmp_path):
    from exms_gym.config import DEFAULT_VEHICLE, load_vehicle_config

    file = tmp_path / "v.yaml"
    file.write_text(DEFAULT_VEHICLE.read_text())
    assert load_vehicle_config(file).vehicle.mass_kg == 13430.0
    file.write_text(DEFAULT_VEHICLE.read_text().replace("13430.0", "14000.0", 1))
    assert load_vehicle_config(file).vehicle.mass_kg == 14000.0


def test_the_environment_takes_a_vehicle_file_or_config(tmp_path):
    import gymnasium as gym

    import exms_gym  # noqa: F401
    from exms_gym.config import DEFAULT_VEHICLE, load_vehicle_config

    file = tmp_path / "heavy.yaml"
    file.write_text(DEFAULT_VEHICLE.read_text().replace("13430.0", "14000.0", 1))
    cyc = str(_cycle(tmp_path / "c.csv"))
    env = gym.make("ExergyHEV-v0", missions=cyc, cfg=str(file))
    assert env.unwrapped.pt.cfg.vehicle.mass_kg == 14000.0
    env = gym.make("ExergyHEV-v0", missions=cyc, cfg=load_vehicle_config(file))
    assert env.unwrapped.pt.cfg.vehicle.mass_kg == 14000.0
    env.reset(seed=0, options={})  # an empty mapping is no option


@pytest.mark.parametrize(
    ("args", "names"),
    [
        (["dp", "solve", "--mission", "munsonn", "--no-progress"], ["munsonn", "--mission"]),
        (["dp", "solve", "--mission", "munson", "--aux-kw", "nan"], ["--aux-kw"]),
        (["missions", "show", "{big}"], ["row 2", "time_s"]),
        (["evaluate", "--out", "{tmp}/e", "--policies", "foo"], ["'foo'", "--policies"]),
    ],
    ids=["unknown-mission", "aux-nan", "resample-limit", "unknown-policy"],
)
def test_end_to_end_one_line_and_exit_code_2(tmp_path, args, names):
    big = tmp_path / "g.csv"
    big.write_text("time_s,speed_mps,grade\n0,0,0\n100000000,0,0\n")
    argv = [a.format(big=big, tmp=tmp_path) for a in args]
    res = subprocess.run([sys.executable, "-c", "from agents.cli import main; main()", *argv],
                         capture_output=True, text=True, timeout=120, cwd=tmp_path)  # fmt: skip
    assert res.returncode == 2, res.stdout + res.stderr
    assert "Traceback" not in res.stdout + res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr
    assert all(n in lines[0] for n in names), lines[0]
