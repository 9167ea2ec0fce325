"""Sweeps on Ray (`exms sweep`): a row per run, reruns that skip what is done, failures
recorded, runs spread over the nodes of a cluster; the spec's checks and the vehicle
overrides."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import ray  # the sweep extra, which make test installs: pip install -e ".[test,sweep]"
import yaml
from typer.testing import CliRunner

from agents.cli import app
from agents.sweep import SweepError, expand, parse_spec, run_sweep
from exms_gym.config import ConfigError, load_vehicle_config, with_overrides

COARSE = {"d_soc": 0.005, "d_temp_c": 5.0, "d_p_batt_w": 5000.0}
WEIGHT_SETS = ["fuel", {"fuel": 1, "heat_exergy": 0.5}, {"heat_exergy": 1}]


@pytest.fixture(scope="module")
def local_ray():
    """One local Ray for the module's sweeps (run_sweep joins it rather than start one)."""
    if not ray.is_initialized():
        ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def _spec(tmp_path, **axes):
    (tmp_path / "coarse.yaml").write_text(yaml.safe_dump(COARSE))
    data = {"kind": "dp", "missions": ["munson", "munson-slope"], "objectives": WEIGHT_SETS,
            "grid": "coarse.yaml", "horizon_s": 60, **axes}  # fmt: skip
    (tmp_path / "spec.yaml").write_text(yaml.safe_dump(data))
    return tmp_path / "spec.yaml"


def _infeasible_cycle(tmp_path):
    """A climb at 30 m/s up a 50 % grade: far beyond what the motors deliver."""
    t = np.arange(31.0)
    path = tmp_path / "wall.csv"
    pd.DataFrame({"time_s": t, "speed_mps": 30.0, "grade": 0.5}).to_csv(path, index=False)
    return path


def test_a_sweep_writes_a_row_per_run_and_a_rerun_runs_only_the_missing_one(tmp_path, local_ray):
    spec = _spec(tmp_path)
    out = tmp_path / "out"
    df = run_sweep(spec, out, progress=False)
    assert len(df) == 6 and df["run_key"].nunique() == 6
    assert (df["status"] == "ok").all(), df["error"].tolist()
    assert sorted(df["objective"].unique()) == ["fuel", "fuel=1,heat_exergy=0.5", "heat_exergy"]
    assert set(df["mission"]) == {"munson", "munson-slope"}
    own = {"fuel": "fuel_kg", "exergy_destruction": "exergy_destruction_mj",
           "heat_exergy": "heat_exergy_mj"}  # fmt: skip
    for _, r in df.iterrows():
        if r["objective"] in own:
            assert r["objective_value"] == pytest.approx(r[own[r["objective"]]], rel=1e-12)
        assert r["fuel_kg"] > 0 and abs(r["soc_final"] - 0.6) < 0.01
        assert r["wall_time_s"] > 0 and r["hostname"] and r["node_id"] and r["memory_gb"] > 0

    table = out / "results.csv"
    lines = table.read_text().splitlines()
    assert len(lines) == 7  # the header and six rows
    dropped = lines.pop(3)
    table.write_text("\n".join(lines) + "\n")
    again = run_sweep(spec, out, progress=False)
    after = table.read_text().splitlines()
    assert after[:6] == lines  # the five rows kept are untouched, and nothing else ran
    assert len(after) == 7 and after[6].split(",")[0] == dropped.split(",")[0]
    key = dropped.split(",")[0]
    assert len(again) == 6
    before = df.set_index("run_key").loc[key, "fuel_kg"]
    assert again.set_index("run_key").loc[key, "fuel_kg"] == pytest.approx(before, rel=1e-12)

    # the command line finds nothing left to run, and says so
    res = CliRunner().invoke(app, ["sweep", str(spec), "--out", str(out), "--no-progress"])
    assert res.exit_code == 0, res.output
    assert "6 runs" in res.output and "6 ok" in res.output
    assert table.read_text().splitlines() == after


def test_a_failing_run_is_recorded_and_the_others_finish(tmp_path, local_ray):
    wall = _infeasible_cycle(tmp_path)
    spec = _spec(tmp_path, missions=["munson"], cycles=[wall.name], objectives=["fuel"])
    out = tmp_path / "out"
    df = run_sweep(spec, out, progress=False)
    assert list(df["mission"]) == ["munson", "wall"]
    ok, bad = df.iloc[0], df.iloc[1]
    assert ok["status"] == "ok" and ok["fuel_kg"] > 0
    assert bad["status"] == "failed" and "MissionInfeasibleError" in bad["error"]
    assert np.isnan(bad["fuel_kg"])
    assert "Traceback" in (out / "errors" / f"{bad['run_key']}.txt").read_text()
    # a rerun leaves the failure alone; asked to, it runs it again (and it fails again)
    rows = len((out / "results.csv").read_text().splitlines())
    run_sweep(spec, out, progress=False)
    assert len((out / "results.csv").read_text().splitlines()) == rows
    again = run_sweep(spec, out, progress=False, retry_failed=True)
    assert len((out / "results.csv").read_text().splitlines()) == rows + 1
    assert list(again["status"]) == ["ok", "failed"]


def test_a_vehicle_override_reaches_the_physics(tmp_path, local_ray):
    key = "generator.thermal_capacity_j_per_k"
    spec = _spec(tmp_path, missions=["munson-slope"], objectives=["fuel"],
                 vehicle={key: [29126.0, 759900.0]})  # fmt: skip
    df = run_sweep(spec, tmp_path / "out", progress=False)
    assert list(df[f"vehicle.{key}"]) == [29126.0, 759900.0] and (df["status"] == "ok").all()
    # over the 60 s horizon a generator 26 times lighter heats faster
    assert df["t_gen_max_c"].iloc[0] > df["t_gen_max_c"].iloc[1] + 0.5


def test_the_content_key_follows_the_inputs_and_the_cycle_file(tmp_path):
    cyc = tmp_path / "c.csv"
    pd.DataFrame({"time_s": np.arange(11.0), "speed_mps": 5.0}).to_csv(cyc, index=False)
    base = {"kind": "dp", "cycles": ["c.csv"], "horizon_s": 5}
    key = expand(parse_spec({**base, "objectives": ["fuel"]}, base=tmp_path))[0].key
    same = expand(parse_spec({**base, "objectives": [{"fuel": 1}]}, base=tmp_path))[0].key
    other = expand(parse_spec({**base, "objectives": ["heat_exergy"]}, base=tmp_path))[0].key
    assert key == same and key != other
    pd.DataFrame({"time_s": np.arange(11.0), "speed_mps": 6.0}).to_csv(cyc, index=False)
    edited = expand(parse_spec({**base, "objectives": ["fuel"]}, base=tmp_path))[0].key
    assert edited != key
    runs = expand(parse_spec({**base, "aux_kw": [None, 10], "vehicle": {
        "vehicle.mass_kg": [12000, 14000]}}, base=tmp_path))  # fmt: skip
    assert len({r.key for r in runs}) == 4 and len(runs[0].payload["mission"]["time_s"]) == 6


@pytest.mark.parametrize(
    "change, fragment",
    [
        ({"extra": 1}, "extra: unknown key"),
        ({"objectives": ["fuel", "fule"]}, "objectives[1]: unknown objective 'fule'"),
        ({"objectives": [{"fuel": True}]}, "objectives[0].fuel: a weight"),
        ({"objectives": [{"fuel": -1, "heat_exergy": 1}]}, "objectives[0].fuel"),
        ({"aux_kw": [float("nan")]}, "aux_kw[0]"),
        ({"missions": ["munsun"]}, "missions[0]: unknown mission 'munsun'"),
        ({"grid": ["nope"]}, "grid[0]"),
        ({"vehicle": {"generator.nope": [1]}}, "vehicle.generator.nope[0]"),
        ({"vehicle": {"battery.soc_min": [0.9]}}, "vehicle.battery.soc_min[0]"),
        # keys that go together are checked together; a value refused alone is named
        (  # the default sets both: half of the reading taken out
            {"vehicle": {"engine.light_load_fade": [None]}},
            "vehicle.engine.light_load_fade[0]: overrides: invalid vehicle configuration: "
            "engine: light_load_fuel and light_load_fade go together",
        ),
        (
            {"vehicle": {"engine.light_load_fade": [None], "vehicle.mass_kg": [14000]}},
            "vehicle (engine.light_load_fade: None, vehicle.mass_kg: 14000): overrides",
        ),
        (
            {
                "vehicle": {
                    "engine.light_load_fuel": ["vecto_6_9l"],
                    "engine.light_load_fade": [0.06, 2.0],
                }
            },
            "vehicle.engine.light_load_fade[1]",
        ),
        ({"policies": ["ecms"]}, "policies: a dp sweep takes no policies"),
        ({"kind": "evaluate"}, "policies: an evaluate sweep needs"),
        ({"resources": {"num_cpus": 0}}, "resources.num_cpus"),
    ],
)
def test_the_spec_refuses_bad_values_naming_the_key(change, fragment):
    with pytest.raises(SweepError) as info:
        parse_spec({"kind": "dp", "missions": ["munson"], **change}, "s.yaml")
    assert fragment in str(info.value) and "s.yaml" in str(info.value)


def test_keys_that_go_together_sweep_together():
    runs = expand(parse_spec({"kind": "dp", "missions": ["munson"], "vehicle": {
        "engine.light_load_fuel": ["vecto_6_9l"], "engine.light_load_fade": [0.06, 0.09]}}))  # fmt: skip
    assert sorted(r.payload["cfg"].engine.light_load_fade for r in runs) == [0.06, 0.09]


def test_the_readme_sweep_spec_is_valid():
    import re
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    section = readme.split("## Sweeps on Ray", 1)[1]
    block = re.search(r"```yaml\n(.*?)```", section, flags=re.S).group(1)
    runs = expand(parse_spec(yaml.safe_load(block), "README.md"))
    assert len(runs) == 2 * 3 * 2 * 3 and len({r.key for r in runs}) == len(runs)
    assert {r.inputs["objective"] for r in runs} == {"fuel", "exergy_destruction",
                                                    "fuel=1,heat_exergy=0.5"}  # fmt: skip


def test_the_paper_grid_asks_for_the_memory_its_solve_holds():
    runs = expand(parse_spec({"kind": "dp", "missions": ["munson-slope"], "grid": "paper"}))
    assert len(runs[0].payload["mission"]["time_s"]) == 1801
    assert 5.0e9 < runs[0].memory_bytes < 5.5e9  # README: 5.2 GB peak on the paper grid
    quick = expand(parse_spec({"kind": "dp", "missions": ["munson-slope"]}))[0].memory_bytes
    assert quick < runs[0].memory_bytes / 5


def test_overrides_are_validated_and_leave_the_rest():
    cfg = load_vehicle_config()
    new = with_overrides(cfg, {"generator.heat_transfer_coeff_w_per_k": 40, "vehicle.mass_kg": 1e4})
    assert new.generator.heat_transfer_coeff_w_per_k == 40.0 and new.vehicle.mass_kg == 1e4
    assert new.motor == cfg.motor and new.digest() != cfg.digest()
    assert with_overrides(cfg, {"vehicle.mass_kg": cfg.vehicle.mass_kg}).digest() == cfg.digest()
    for bad, fragment in [({"generator": 1}, "section"), ({"generator.x": 1}, "generator.x"),
                          ({"vehicle.mass_kg": -1}, "vehicle.mass_kg")]:  # fmt: skip
        with pytest.raises(ConfigError, match=fragment.replace(".", r"\.")):
            with_overrides(cfg, bad)


def test_the_command_without_ray_says_how_to_install_it(tmp_path, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    spec = _spec(tmp_path)
    res = CliRunner().invoke(app, ["sweep", str(spec), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    assert 'pip install "exms[sweep]"' in res.output
    assert not (tmp_path / "o" / "results.csv").exists()


def test_the_results_table_drops_a_row_cut_short_by_a_crash(tmp_path, local_ray):
    spec = _spec(tmp_path, missions=["munson"], objectives=["fuel"])
    out = tmp_path / "out"
    run_sweep(spec, out, progress=False)
    table = out / "results.csv"
    good = table.read_text()
    table.write_text(good + good.splitlines()[1][:40])  # half a row, no newline
    df = run_sweep(spec, out, progress=False)
    assert table.read_text() == good and list(df["status"]) == ["ok"]


def test_in_process_runs_give_the_rows_ray_gives(tmp_path, local_ray):
    spec = _spec(tmp_path, missions=["munson-slope"], objectives=["heat_exergy"])
    on_ray = run_sweep(spec, tmp_path / "ray", progress=False)
    here = run_sweep(spec, tmp_path / "here", progress=False, in_process=True)
    assert list(here["run_key"]) == list(on_ray["run_key"])
    assert here["pid"].iloc[0] != on_ray["pid"].iloc[0]
    for col in ("fuel_kg", "heat_exergy_mj", "soc_final", "t_gen_max_c"):
        assert here[col].iloc[0] == pytest.approx(on_ray[col].iloc[0], rel=1e-9), col


def test_an_evaluate_sweep_runs_each_policy_and_its_gap_to_the_dp(tmp_path, local_ray):
    spec = _spec(tmp_path, kind="evaluate", missions=["munson-slope"], objectives=["fuel"],
                 policies=["dp", "power_follower"])  # fmt: skip
    df = run_sweep(spec, tmp_path / "ev", progress=False).set_index("policy")
    assert (df["status"] == "ok").all(), df["error"].tolist()
    assert df.loc["dp", "gap_to_dp_pct"] == 0.0
    j, j_dp = df["objective_value_soc_corrected"], df.loc["dp", "objective_value_soc_corrected"]
    assert df.loc["power_follower", "gap_to_dp_pct"] == pytest.approx(
        100 * (j.iloc[1] - j_dp) / j_dp
    )
    # the DP's controls replayed in the environment cost what the DP's own summary says
    dp = run_sweep(_spec(tmp_path, missions=["munson-slope"], objectives=["fuel"]),
                   tmp_path / "dp", progress=False)  # fmt: skip
    assert df.loc["dp", "fuel_kg"] == pytest.approx(dp["fuel_kg"].iloc[0], rel=1e-9)


def test_runs_spread_over_both_nodes_of_a_cluster(tmp_path):
    from ray.cluster_utils import Cluster

    ray.shutdown()  # the module's local Ray, if a test before started it
    cluster = Cluster(initialize_head=True, head_node_args={
        "num_cpus": 1, "resources": {"sweep_slot": 1}, "include_dashboard": False})  # fmt: skip
    try:
        cluster.add_node(num_cpus=1, resources={"sweep_slot": 1})
        cluster.wait_for_nodes()
        spec = _spec(tmp_path, objectives=["fuel", "heat_exergy"],
                     resources={"custom": {"sweep_slot": 1}, "spread": True})  # fmt: skip
        df = run_sweep(spec, tmp_path / "out", address=cluster.address, progress=False)
        nodes = {n["NodeID"] for n in ray.nodes() if n["Alive"]} if ray.is_initialized() else None
        assert len(df) == 4 and (df["status"] == "ok").all(), df["error"].tolist()
        assert df["node_id"].nunique() == 2
        assert nodes is None or set(df["node_id"]) <= nodes
    finally:
        ray.shutdown()
        cluster.shutdown()


def test_a_local_ray_is_its_own_beside_a_cluster_running_on_this_machine():
    """A cluster started here by another process (here: a Cluster whose driver has left)
    is not joined by a local run, which Ray would then refuse its core count."""
    from ray.cluster_utils import Cluster

    from agents.ray_runtime import ray_session

    ray.shutdown()
    cluster = Cluster(initialize_head=True,
                      head_node_args={"num_cpus": 2, "include_dashboard": False})  # fmt: skip
    try:
        ray.shutdown()  # the cluster keeps running, as one started by `ray start` would
        with ray_session(None, 1) as r:
            assert r.cluster_resources()["CPU"] == 1
            assert r.get_runtime_context().gcs_address != cluster.address
        assert not ray.is_initialized()
    finally:
        ray.shutdown()
        cluster.shutdown()
