"""Vehicle profiles and overlays (``exms_gym.profiles``), and the vehicle reaching the
environment, the DP and the records of the results."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import pytest
import yaml
from typer.testing import CliRunner

import exms_gym  # noqa: F401 - registers the environment
from agents.cli import app
from exms_gym.config import (
    DEFAULT_VEHICLE,
    ConfigError,
    VehicleConfig,
    config_path,
    load_vehicle_config,
    load_vehicle_config_with_sources,
)
from exms_gym.profiles import (
    DEFAULT_PROFILE,
    OVERRIDE_SOURCE,
    PROFILES,
    Vehicle,
    load_vehicle,
    profile_path,
)

# the keys m_atv-paper changes (docs/modelling.md §11) and their literal readings
PAPER_READINGS = {
    "generator.friction_law": "text",
    "generator.reactances": "constant",
    "generator.destruction_terms": "eq11",
    "genset.positive_x_others": "allowed",
    "generator.thermal_capacity_j_per_k": 759900.0,  # m c_p, as m_atv (docs/modelling.md §12.4)
    "engine.wall_temp_k": 522.0,
}


def _value(cfg, path: str):
    node = cfg
    for part in path.split("."):
        node = getattr(node, part)
    return node


def _flat(cfg) -> dict[str, object]:
    return {f"{s}.{k}": v for s, sec in cfg.model_dump().items() for k, v in sec.items()}


def test_the_shipped_profiles_are_the_files_of_the_vehicle_folder():
    files = sorted(p.stem for p in config_path("vehicle").glob("*.yaml"))
    assert sorted(PROFILES) == files
    assert DEFAULT_PROFILE == "m_atv" and profile_path("m_atv") == DEFAULT_VEHICLE


def test_the_default_profile_is_the_m_atv_file():
    v = load_vehicle()
    cfg, sources = load_vehicle_config_with_sources(DEFAULT_VEHICLE)
    assert (v.name, v.overrides) == ("m_atv", ())
    assert v.digest == cfg.digest() == load_vehicle_config().digest()
    assert v.cfg == cfg and v.sources == sources
    assert load_vehicle("m_atv").digest == v.digest == load_vehicle(DEFAULT_VEHICLE).digest
    assert load_vehicle(v) is v


def test_m_atv_paper_is_m_atv_seiliger_with_the_literal_readings():
    paper, base = load_vehicle("m_atv-paper"), load_vehicle("m_atv-seiliger")
    assert paper.name == "m_atv-paper" and paper.digest != base.digest
    for key, want in PAPER_READINGS.items():
        assert _value(paper.cfg, key) == want, key
    a, b = _flat(paper.cfg), _flat(base.cfg)
    changed = {k for k in a if a[k] != b[k]}
    assert changed == {k for k in PAPER_READINGS if _value(base.cfg, k) != PAPER_READINGS[k]}
    # each of its keys carries its own source; every other key keeps the base's
    assert set(paper.sources) == set(base.sources)
    for key in paper.sources:
        assert (paper.sources[key] != base.sources[key]) == (key in PAPER_READINGS), key
    assert "Calibrated" in paper.sources["engine.wall_temp_k"]
    assert "29.126" in paper.sources["generator.thermal_capacity_j_per_k"]


def test_m_atv_seiliger_is_m_atv_with_the_trace_and_its_scale():
    """An overlay that takes optional readings out (the burn duration and the light-load
    lift, set to null) and names the trace: its keys and their sources differ from m_atv's,
    every other value is m_atv's; the trace named is the trace left out, so its digest is
    that of a configuration without the keys it nulls."""
    import json

    trace, base = load_vehicle("m_atv-seiliger"), load_vehicle()
    assert base.cfg.engine.first_law and base.cfg.engine.burn_duration_deg == 40.0
    assert trace.cfg.engine.cycle_model is None and not trace.cfg.engine.first_law
    assert trace.cfg.engine.burn_duration_deg is None
    a, b = _flat(trace.cfg), _flat(base.cfg)
    trace_keys = ("engine.cycle_model", "engine.burn_duration_deg", "engine.woschni_scale",
                  "engine.light_load_fuel", "engine.light_load_fade")  # fmt: skip
    assert {k for k in b if a.get(k) != b[k]} == set(trace_keys)
    assert trace.cfg.engine.light_load_fuel is None and trace.cfg.engine.light_load_fade is None
    for key in trace_keys:
        assert trace.sources[key] != base.sources[key], key
    assert "Calibrated" in trace.sources["engine.woschni_scale"]
    left_out = trace.cfg.model_dump()
    for key in (k for k in trace_keys if a[k] is None):  # the four the overlay nulls
        del left_out["engine"][key.removeprefix("engine.")]
    assert trace.digest == VehicleConfig.model_validate(left_out).digest()
    from exms_gym.config import shipped_path

    meta = shipped_path("agents", "data", "policies", "ppo-fuel", "meta.json")
    assert json.loads(meta.read_text())["vehicle_digest"] == base.digest


def _write(path: Path, data) -> Path:
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data))
    return path


def test_an_overlay_takes_nested_and_dotted_keys_and_a_base_file(tmp_path):
    src = "a test overlay"
    one = _write(tmp_path / "one.yaml", {
        "base": "m_atv",
        "generator": {"friction_law": {"value": "text", "source": src}},
        "vehicle.mass_kg": {"value": 14000.0, "source": src},
        "battery.r0_cell_ohm": {"value": [0.03] * 11, "source": src},
    })  # fmt: skip
    v = load_vehicle(one)
    assert v.name == "one" and v.path == one
    assert v.cfg.generator.friction_law == "text" and v.cfg.vehicle.mass_kg == 14000.0
    assert v.cfg.battery.r0_cell_ohm == (0.03,) * 11
    assert v.sources["vehicle.mass_kg"] == src
    # an overlay over that overlay, by a path relative to it
    (tmp_path / "sub").mkdir()
    two = _write(tmp_path / "sub" / "two.yaml", {
        "base": "../one.yaml", "vehicle.mass_kg": {"value": 15000.0, "source": "two"}})  # fmt: skip
    w = load_vehicle(str(two))
    assert w.cfg.vehicle.mass_kg == 15000.0 and w.cfg.generator.friction_law == "text"
    assert w.sources["vehicle.mass_kg"] == "two" and w.sources["generator.friction_law"] == src
    # an overlay that changes nothing is its base
    same = _write(tmp_path / "same.yaml", {"base": "m_atv-paper"})
    assert load_vehicle(same).digest == load_vehicle("m_atv-paper").digest


@pytest.mark.parametrize(("data", "fragments"), [
    ({"base": "m_atv", "generator.friction": {"value": "text", "source": "s"}},
     ["bad.yaml", "generator.friction", "unknown key path"]),
    ({"base": "m_atv", "generatr": {"friction_law": {"value": "text", "source": "s"}}},
     ["bad.yaml", "generatr.friction_law", "unknown key path"]),
    ({"base": "m_atv", "generator.friction_law": {"value": "text"}},
     ["bad.yaml", "generator.friction_law", "source"]),
    ({"base": "m_atv", "generator.friction_law": {"value": "text", "source": ""}},
     ["bad.yaml", "generator.friction_law", "source"]),
    ({"base": "m_atv", "generator.friction_law": "text"},
     ["bad.yaml", "generator.friction_law", "{value, source}"]),
    ({"base": "m_atv", "generator": {"value": 1, "source": "s"}},
     ["bad.yaml", "generator", "section"]),
    ({"base": "m_atv", "generator.friction_law": {"value": "linear", "source": "s"}},
     ["bad.yaml", "generator.friction_law"]),
    ({"base": "m_atv", "vehicle.mass_kg": {"value": True, "source": "s"}},
     ["bad.yaml", "vehicle.mass_kg"]),
    ({"base": "m_atvv"}, ["bad.yaml", "base", "m_atvv", "m_atv, m_atv-paper"]),
    ({"base": "nope.yaml"}, ["bad.yaml", "base", "nope.yaml"]),
    ({"base": 3}, ["bad.yaml", "base"]),
])  # fmt: skip
def test_a_bad_overlay_is_refused_naming_the_file_and_the_key(tmp_path, data, fragments):
    with pytest.raises(ConfigError) as info:
        load_vehicle(_write(tmp_path / "bad.yaml", data))
    for f in fragments:
        assert f in str(info.value), str(info.value)


def test_a_cycle_of_bases_is_refused(tmp_path):
    _write(tmp_path / "a.yaml", {"base": "b.yaml"})
    _write(tmp_path / "b.yaml", {"base": "c.yaml"})
    _write(tmp_path / "c.yaml", {"base": "a.yaml"})
    with pytest.raises(ConfigError, match=r"base: a cycle of bases \(a.yaml -> b.yaml -> c.yaml "
                       r"-> a.yaml\)"):  # fmt: skip
        load_vehicle(tmp_path / "a.yaml")
    _write(tmp_path / "self.yaml", {"base": "self.yaml"})
    with pytest.raises(ConfigError, match="self.yaml: base: a cycle"):
        load_vehicle(tmp_path / "self.yaml")


def test_the_vehicle_options_help_names_every_shipped_profile():
    from agents.cli.common import VEHICLE_HELP

    assert VEHICLE_HELP.split(" | ") == [f"{DEFAULT_PROFILE} (default)",
                                         *(p for p in PROFILES if p != DEFAULT_PROFILE), "FILE."]  # fmt: skip


def test_an_unknown_profile_lists_the_shipped_ones(tmp_path):
    with pytest.raises(ConfigError, match="unknown vehicle profile 'm_atvv'; expected one of "
                       "m_atv, m_atv-paper"):  # fmt: skip
        load_vehicle("m_atvv")
    with pytest.raises(ConfigError, match="no such vehicle configuration file"):
        load_vehicle(tmp_path / "missing.yaml")
    with pytest.raises(ConfigError, match="a vehicle is a profile name"):
        load_vehicle(3)  # type: ignore[arg-type]


def test_overrides_by_key_path_are_validated_and_recorded():
    key = "motor.iron_loss_w_per_rad_s_1p5"
    v = load_vehicle("m_atv-paper", {key: 0.4, "generator.friction_law": "viscous"})
    assert v.cfg.motor.iron_loss_w_per_rad_s_1p5 == 0.4
    assert v.cfg.generator.friction_law == "viscous" and v.cfg.engine.wall_temp_k == 522.0
    assert v.sources[key] == OVERRIDE_SOURCE and v.name == "m_atv-paper"
    assert v.overrides == ((key, 0.4), ("generator.friction_law", "viscous"))
    assert v.digest not in (load_vehicle("m_atv-paper").digest, load_vehicle().digest)
    w = load_vehicle(v, {"vehicle.mass_kg": 12000.0})  # on a Vehicle: after its own
    assert w.overrides == (*v.overrides, ("vehicle.mass_kg", 12000.0))
    assert w.cfg.motor.iron_loss_w_per_rad_s_1p5 == 0.4
    with pytest.raises(ConfigError, match=r"generator\.nope"):
        load_vehicle(None, {"generator.nope": 1})
    with pytest.raises(ConfigError, match=r"generator\.reactances"):
        load_vehicle(None, {"generator.reactances": "scaled-ish"})


def test_the_environment_takes_the_vehicle_and_cfg_is_its_alias(tmp_path):
    paper = load_vehicle("m_atv-paper")
    for kwargs in ({"vehicle": "m_atv-paper"}, {"vehicle": paper}, {"cfg": "m_atv-paper"},
                   {"vehicle": paper.cfg}, {"cfg": str(paper.path)}):  # fmt: skip
        env = gym.make("ExergyHEV-v0", **kwargs)
        assert env.unwrapped.pt.cfg.digest() == paper.digest, kwargs
    env = gym.make("ExergyHEV-v0")
    assert env.unwrapped.pt.cfg.digest() == load_vehicle().digest
    with pytest.raises(ValueError, match="not both"):
        gym.make("ExergyHEV-v0", vehicle="m_atv", cfg="m_atv")
    with pytest.raises(ValueError, match="m_atv, m_atv-paper"):
        gym.make("ExergyHEV-v0", vehicle="paper")
    with pytest.raises(ValueError, match="different vehicles"):
        gym.make("ExergyHEV-v0", vehicle="m_atv-paper", powertrain=env.unwrapped.pt)


def test_the_vehicle_option_reaches_the_solver_and_is_recorded(tmp_path):
    """``exms dp solve --vehicle m_atv-paper`` on a short cycle: the summary records the
    profile and its digest, another than the default's, and its physics is the paper's."""
    cycle = tmp_path / "short.csv"
    cycle.write_text("time_s,speed_mps,grade\n" + "".join(
        f"{t},{min(0.5 * t, 10.0):g},0.02\n" for t in range(41)))  # fmt: skip
    summaries = {}
    for vehicle in ("m_atv", "m_atv-paper"):
        out = tmp_path / vehicle
        res = CliRunner().invoke(app, ["dp", "solve", "--cycle", str(cycle), "--vehicle", vehicle,
                                       "--out", str(out), "--no-progress"])  # fmt: skip
        assert res.exit_code == 0, res.output
        summaries[vehicle] = json.loads((out / "summary.json").read_text())
    for vehicle, summ in summaries.items():
        assert summ["vehicle"] == vehicle
        assert summ["vehicle_digest"] == load_vehicle(vehicle).digest
    a, b = summaries["m_atv"], summaries["m_atv-paper"]
    assert a["vehicle_digest"] != b["vehicle_digest"]
    assert a["fuel_kg"] != b["fuel_kg"]  # another genset: text friction, constant reactances
    res = CliRunner().invoke(app, ["dp", "solve", "--cycle", str(cycle), "--vehicle", "paper",
                                   "--out", str(tmp_path / "x"), "--no-progress"])  # fmt: skip
    assert res.exit_code == 2 and "m_atv, m_atv-paper" in res.output and "--vehicle" in res.output


def test_the_python_apis_take_the_vehicle(tmp_path):
    from agents.dp_runs import build_problem
    from agents.evaluate import evaluate
    from agents.sweep_spec import expand, parse_spec

    cycle = tmp_path / "short.csv"
    cycle.write_text("time_s,speed_mps,grade\n" + "".join(
        f"{t},{min(0.5 * t, 8.0):g},0.0\n" for t in range(31)))  # fmt: skip
    paper = load_vehicle("m_atv-paper")
    p = build_problem(cycle=cycle, vehicle="m_atv-paper")
    assert p.pt.cfg.digest() == paper.digest and isinstance(p.vehicle, Vehicle)
    df = evaluate(["thermostat"], [str(cycle)], ["fuel"], tmp_path / "ev", figures=False,
                  progress=False, vehicle=paper)  # fmt: skip
    assert set(df["vehicle"]) == {"m_atv-paper"} and set(df["vehicle_digest"]) == {paper.digest}
    spec = parse_spec({"kind": "dp", "cycles": [str(cycle)], "vehicle": "m_atv-paper"})
    (run,) = expand(spec)
    assert run.payload["cfg"].digest() == paper.digest
    assert (run.inputs["vehicle"], run.inputs["vehicle_digest"]) == ("m_atv-paper", paper.digest)
    both = expand(parse_spec({"kind": "dp", "cycles": [str(cycle)], "vehicle": {
        "base": ["m_atv", "m_atv-paper"], "vehicle.mass_kg": [12000, 14000]}}))  # fmt: skip
    assert len({r.key for r in both}) == 4
    assert [r.inputs["vehicle"] for r in both] == ["m_atv"] * 2 + ["m_atv-paper"] * 2


def test_the_paper_wall_temperature_gives_the_papers_least_heat_exergy():
    """m_atv-paper's calibration: 2.4 kW of heat exergy at idle (the paper's least), with
    X_others > 0 there, which its reading allows; its base m_atv-seiliger keeps
    X_others < 0 at 1.70 kW, and m_atv's first-law cycle with a margin, at 1.11 kW with the
    lifted light-load fuel (§6.12; 1.37 kW on the Willans line alone)."""
    import numpy as np

    from exms_gym.components.engine import DieselEngine

    idle = {}
    for name in ("m_atv", "m_atv-paper", "m_atv-seiliger"):
        cfg = load_vehicle(name).cfg
        idle[name] = DieselEngine(cfg.engine, cfg.reference).evaluate(800 * np.pi / 30, 0.0)
    assert -float(idle["m_atv-paper"].x_heat_w) == pytest.approx(2400.0, abs=10.0)
    assert float(idle["m_atv-paper"].x_others_w) > 0.0
    assert -float(idle["m_atv-seiliger"].x_heat_w) == pytest.approx(1700.0, abs=10.0)
    assert float(idle["m_atv-seiliger"].x_others_w) < 0.0
    assert -float(idle["m_atv"].x_heat_w) == pytest.approx(1110.0, abs=10.0)
    assert float(idle["m_atv"].x_others_w) < -1000.0
