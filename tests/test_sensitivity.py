"""The sensitivity study (`exms sensitivity`): the study file's checks, the one-at-a-time
expansion, the tornado's metrics computed from each variant's own runs, and a rerun that
runs nothing twice."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from agents.reports.findings import CLAIMS, holds
from agents.reports.sensitivity import (
    NO_FLIP,
    explanations,
    flip_summary,
    flip_table,
    tornado_table,
)
from agents.sensitivity import results_table, run_study
from agents.sensitivity_spec import (
    StudyError,
    expand_study,
    load_study,
    parse_study,
    variant_spec,
)
from agents.sweep import expand, parse_spec
from exms_gym.profiles import load_vehicle
from tests.test_config_sources import test_every_source_can_be_found as source_can_be_found

COARSE = {"d_soc": 0.005, "d_temp_c": 5.0, "d_p_batt_w": 5000.0}
GOOD = {"label": "generator thermal capacity", "unit": "J/K",
        "set": "generator.thermal_capacity_j_per_k", "values": [150000.0],
        "source": "docs/modelling.md §12.1"}  # fmt: skip


def _study(**parameters):
    return {"missions": ["munson"], "objectives": ["fuel", "heat_exergy"], "grid": "quick",
            "parameters": parameters or {"c_gen": GOOD}}  # fmt: skip


def _leaves(d, prefix=""):
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_leaves(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def test_the_shipped_study_is_valid_and_every_range_has_a_findable_source():
    study = load_study()
    assert set(study.missions) == {"munson", "munson-slope", "munson-slope-aux40"}
    assert len(study.objectives) == 3 and study.grid == "quick"
    for name, p in study.parameters.items():
        # the rule every source of a shipped configuration follows
        source_can_be_found("configs/sweeps/sensitivity.yaml", f"parameters.{name}", p.source)
    # it is valid around the paper's profile as well
    load_study(base="m_atv-paper")


def test_a_study_around_another_profile_changes_that_profile():
    study = parse_study(_study(), base="m_atv-paper")
    base, variant = expand_study(study, "m_atv-paper")
    paper = load_vehicle("m_atv-paper")
    assert base.cfg.digest() == paper.digest
    over = {"generator.thermal_capacity_j_per_k": 150000.0}
    assert variant.cfg.digest() == load_vehicle("m_atv-paper", over).digest
    (run,) = [r for r in expand(variant_spec(study, variant)) if r.inputs["objective"] == "fuel"]
    assert run.payload["cfg"].digest() == variant.cfg.digest()
    assert run.inputs["vehicle"] == "m_atv-paper"


@pytest.mark.parametrize(
    ("change", "where", "says"),
    [
        ({"set": "engine.no_such_key"}, "parameters.c_gen.set", "unknown key path"),
        ({"set": "engine"}, "parameters.c_gen.set", "unknown key path"),
        ({"source": None}, "parameters.c_gen.source", "missing key"),
        ({"source": "  "}, "parameters.c_gen.source", "should match"),
        ({"values": [-5.0]}, "parameters.c_gen.values[0]", "thermal_capacity_j_per_k"),
        ({"values": ["warm"]}, "parameters.c_gen.values[0]", "refused"),
        ({"values": []}, "parameters.c_gen.values", "at least 1"),
        ({"values": [1e5, 1e5]}, "parameters.c_gen.values", "given twice"),
        ({"scale": ["motor.copper_loss_w_per_nm2"]}, "parameters.c_gen", "either set"),
        ({"colour": "red"}, "parameters.c_gen.colour", "unknown key"),
        ({"with": {"engine.nope": 1}}, "parameters.c_gen.with", "unknown key path"),
        ({"with": {"generator.thermal_capacity_j_per_k": 1.0}}, "parameters.c_gen.with", "own key"),
        (
            {"with": {"genset.positive_x_others": "sometimes"}},
            "parameters.c_gen.values[0]",
            "positive_x_others",
        ),
    ],
)
def test_a_bad_parameter_is_refused_naming_its_key(change, where, says):
    p = {**GOOD, **change}
    p = {k: v for k, v in p.items() if v is not None}
    with pytest.raises(StudyError, match="invalid sensitivity study") as err:
        parse_study(_study(c_gen=p), "s.yaml")
    assert f"s.yaml: {where}" in str(err.value) and says in str(err.value)


@pytest.mark.parametrize(
    ("p", "where"),
    [
        ({"scale": ["motor.copper_loss_w_per_nm2"], "values": [0.0]}, "values[0]"),
        ({"scale": ["motor.copper_loss_w_per_nm2"], "values": [True]}, "values[0]"),
        ({"scale": ["generator.friction_law_x"], "values": [2.0]}, "scale"),
        ({"scale": ["battery.ocv_model"], "values": [2.0]}, "scale"),
    ],
)
def test_a_bad_scale_is_refused(p, where):
    with pytest.raises(StudyError) as err:
        parse_study(_study(m={"label": "m", "source": "docs/modelling.md §3.2", **p}))
    assert f"parameters.m.{where}:" in str(err.value)


LIGHT_LOAD = {"label": "light-load fuel", "unit": "τ/τ_fl", "set": "engine.light_load_fade",
              "with": {"engine.light_load_fuel": "vecto_6_9l"}, "values": [0.05, 0.09],
              "source": "docs/modelling.md §6.12"}  # fmt: skip


def test_a_parameter_may_set_a_reading_the_base_leaves_out():
    study = parse_study(_study(light=LIGHT_LOAD), base="m_atv-seiliger")
    base, *variants = expand_study(study, "m_atv-seiliger")
    assert base.cfg.engine.light_load_fuel is None
    assert [(v.cfg.engine.light_load_fuel, v.cfg.engine.light_load_fade) for v in variants] == [
        ("vecto_6_9l", 0.05), ("vecto_6_9l", 0.09)]  # fmt: skip
    # but not scale it, nor set it to what the reading refuses, nor set half of it
    for bad, where in (({"set": None, "scale": ["engine.light_load_fade"]}, "scale"),
                       ({"values": [1.5]}, "values[0]"), ({"with": {}}, "values[0]")):  # fmt: skip
        p = {k: v for k, v in {**LIGHT_LOAD, **bad}.items() if v is not None}
        with pytest.raises(StudyError) as err:
            parse_study(_study(light=p), "s.yaml", base="m_atv-seiliger")
        assert f"s.yaml: parameters.light.{where}" in str(err.value)


def test_a_bad_mission_objective_or_grid_is_refused():
    for key, bad in (("missions", ["nowhere"]), ("objectives", ["speed"]), ("grid", "nope")):
        with pytest.raises(StudyError, match=key):
            parse_study({**_study(), key: bad})


def test_one_at_a_time_is_the_base_and_one_change_per_variant():
    cfg = load_vehicle().cfg
    own = cfg.generator.thermal_capacity_j_per_k
    motor = ["motor.copper_loss_w_per_nm2", "motor.iron_loss_w_per_rad_s_1p5"]
    study = parse_study(_study(
        # the base's own value is no variant
        c_gen={**GOOD, "values": [own, 150000.0, 600000.0]},
        motor={"label": "motor losses", "scale": motor, "values": [0.5, 1.0], "source": "§3.2"},
        cool={"label": "cool wall, filtered", "set": "engine.wall_temp_k", "values": [430.0],
              "with": {"genset.positive_x_others": "infeasible"}, "source": "§11.4"},
    ))  # fmt: skip
    variants = expand_study(study)
    assert [v.name for v in variants] == ["base", "c_gen=150000.0", "c_gen=600000.0",
                                          "motor=0.5", "cool=430.0"]  # fmt: skip
    base = _leaves(cfg.model_dump())
    assert variants[0].overrides == {} and _leaves(variants[0].cfg.model_dump()) == base
    for v in variants[1:]:
        mine = _leaves(v.cfg.model_dump())
        changed = {k for k in base if mine[k] != base[k]}
        assert changed == set(study.parameters[v.parameter].changes), v.name
    assert set(study.parameters["cool"].changes) == {"engine.wall_temp_k",
                                                     "genset.positive_x_others"}  # fmt: skip
    scaled = _leaves(variants[3].cfg.model_dump())
    for k in motor:
        assert scaled[k] == pytest.approx(0.5 * base[k], rel=1e-15)
    assert variants[1].cfg.generator.thermal_capacity_j_per_k == 150000.0
    # each variant is one sweep of every mission and objective, with its own run keys
    keys = [{r.key for r in expand(variant_spec(study, v))} for v in variants]
    assert all(len(k) == 2 for k in keys) and len(set().union(*keys)) == 10


def test_a_sweep_keeps_trajectories_only_when_asked_and_only_for_dp(tmp_path):
    spec = {"kind": "dp", "missions": ["munson"], "horizon_s": 5}
    plain, kept = expand(parse_spec(spec))[0], expand(parse_spec({**spec, "trajectories": True}))[0]
    assert (
        plain.key != kept.key and kept.payload["trajectories"] and not plain.payload["trajectories"]
    )
    with pytest.raises(ValueError, match="trajectories"):
        parse_spec({"kind": "evaluate", "missions": ["munson"], "policies": ["thermostat"],
                    "trajectories": True})  # fmt: skip


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """A tiny study (two missions cut to 120 s, a coarse grid, two objectives, one
    parameter of two values), run once in this process."""
    folder = tmp_path_factory.mktemp("study")
    (folder / "coarse.yaml").write_text(yaml.safe_dump(COARSE))
    data = {"missions": ["munson-slope", "munson-slope-aux40"],
            "objectives": ["fuel", "heat_exergy"], "grid": "coarse.yaml", "horizon_s": 120,
            "parameters": {"h_gen": {"label": "generator heat transfer", "unit": "W/K",
                                     "set": "generator.heat_transfer_coeff_w_per_k",
                                     "values": [20.0, 200.0], "source": "a test"}}}  # fmt: skip
    (folder / "study.yaml").write_text(yaml.safe_dump(data))
    study = load_study(folder / "study.yaml")
    out = folder / "out"
    logs: list[str] = []
    frame = run_study(study, out, in_process=True, progress=False, log=logs.append)
    return study, out, frame, logs


def test_the_tornado_metric_is_the_finding_computed_from_the_variants_own_runs(tiny):
    study, out, frame, _ = tiny
    table = results_table(out / "runs")
    tornado = tornado_table(frame)
    assert set(tornado["parameter"]) == {"h_gen"} and set(tornado["value"]) == {20.0, 200.0}
    for v in expand_study(study):
        runs = {r.key: r.inputs for r in expand(variant_spec(study, v))}
        mine = table[table["run_key"].isin(runs)].set_index(["mission", "objective"])
        got = frame[frame["variant"] == v.name].set_index(["finding", "mission"])
        for m in study.missions:
            ems, ex2 = mine.loc[(m, "fuel")], mine.loc[(m, "heat_exergy")]
            fuel = 100 * (ex2["fuel_kg"] - ems["fuel_kg"]) / ems["fuel_kg"]
            assert got.loc[("exms2_vs_ems_fuel", m), "metric_value"] == pytest.approx(fuel)
            hot = ex2["t_gen_max_c"] - ems["t_gen_max_c"]
            assert got.loc[("exms2_hottest", m), "metric_value"] == pytest.approx(hot)
        # each verdict is the criterion applied to the metric, never written by hand
        for (f, _), r in got.iterrows():
            assert r["verdict"] == holds(r["metric_value"], CLAIMS[f].criterion)
    # a hotter or cooler generator moves T_gen: the variants' metrics differ from the base's
    t = tornado[tornado["finding"] == "exms2_hottest"]
    assert (t["delta"].abs() > 0).any()
    assert (t["flips"] == (t["verdict"] != t["base_verdict"])).all()


def test_flips_and_explanations_follow_the_tornado(tiny):
    _, _, frame, _ = tiny
    tornado = tornado_table(frame)
    flips = flip_table(tornado)
    assert len(flips) == int(tornado["flips"].sum())
    expl = explanations(tornado, frame)
    wrong = frame[(frame["parameter"] == "") & ~frame["verdict"]]
    pairs = set(zip(wrong["finding"], wrong["mission"], strict=True))
    assert {(e["finding"], e["mission"]) for e in expl} == pairs
    summary = flip_summary(flips, ["h_gen", "unused"]).set_index("parameter")["flips"]
    assert summary["unused"] == "—"
    for r in flips.to_dict("records"):
        assert f"{r['finding']} ({r['mission']}) at" in summary[r["parameter"]]
    for e in expl:
        mine = flips[(flips["finding"] == e["finding"]) & (flips["mission"] == e["mission"])]
        assert (e["evidence"] == NO_FLIP) == mine.empty
        assert len(e["readings"]) == len(mine)


def test_a_rerun_skips_what_is_done_and_runs_a_deleted_run_again(tiny):
    study, out, frame, logs = tiny
    file = out / "runs" / "results.csv"
    before = file.read_text()
    again: list[str] = []
    frame2 = run_study(study, out, in_process=True, progress=False, log=again.append)
    assert file.read_text() == before
    assert all("skipped" in line for line in again) and len(again) == 3
    pd.testing.assert_frame_equal(frame, frame2)
    # drop one run's row: only that run runs again
    lines = before.splitlines(keepends=True)
    file.write_text("".join(lines[:-1]))
    third: list[str] = []
    run_study(study, out, in_process=True, progress=False, log=third.append)
    assert sum("skipped" not in line for line in third) == 2  # its variant, then the count
    assert len(file.read_text().splitlines()) == len(lines)


def test_a_first_call_interrupted_before_its_end_is_resumed_not_refused(tiny, monkeypatch):
    import agents.sensitivity as sens
    from agents.inputs import InputError

    study_file = tiny[1].parent / "study.yaml"
    out = tiny[1].parent / "interrupted"
    calls = []

    def interrupted(*args, **kwargs):  # some runs written, then stopped
        calls.append(args[1])
        (args[1] / "runs").mkdir(exist_ok=True)
        (args[1] / "runs" / "results.csv").write_text("run_key,status\n")
        raise KeyboardInterrupt

    monkeypatch.setattr(sens, "run_study", interrupted)
    for _ in range(2):  # the second call gets past the folder check to the runs
        with pytest.raises(KeyboardInterrupt):
            sens.sensitivity(out, study_file, in_process=True, progress=False)
    assert calls == [out, out] and (out / "study.json").is_file()
    foreign = tiny[1].parent / "foreign"  # a folder of something else is still refused
    foreign.mkdir()
    (foreign / "notes.txt").write_text("not a study")
    with pytest.raises(InputError, match="holds no earlier sensitivity study"):
        sens.sensitivity(foreign, study_file)


def test_the_cli_refuses_a_bad_study_with_one_line(tmp_path):
    from typer.testing import CliRunner

    from agents.cli import app

    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(_study(c_gen={**GOOD, "set": "engine.nope"})))
    res = CliRunner().invoke(app, ["sensitivity", "--study", str(bad), "--out",
                                   str(tmp_path / "o"), "--in-process"])  # fmt: skip
    assert res.exit_code == 2 and "engine.nope" in res.output
    assert not (tmp_path / "o" / "runs").exists()


def test_the_outputs_and_the_report_section(tiny, tmp_path, html_tables):
    from agents.reports.sensitivity import (
        heat_curves,
        sensitivity_section,
        variant_table,
        write_sensitivity,
    )

    study, _, frame, _ = tiny
    out = tmp_path / "report" / "sensitivity"
    curves = heat_curves(expand_study(study))
    # the ExMS 2 line's running cost at T0 of every variant, its ends on its lower hull
    assert set(curves["variant"]) == {"base", "h_gen=20.0", "h_gen=200.0"}
    for _, g in curves.groupby("variant"):
        assert g["on_hull"].iloc[0] and g["on_hull"].iloc[-1] and (g["heat_kw"] > 0).all()
    table = variant_table(expand_study(study))
    assert list(table["variant"]) == ["base", "h_gen=20.0", "h_gen=200.0"]
    # the maps do not depend on the generator's cooling: the fits and the curve are the same
    assert table["fit_rmse_pct_fuel"].nunique() == 1 and table["heat_min_kw"].nunique() == 1
    assert table["config_digest"].nunique() == 3
    write_sensitivity(out, frame, {"base": "m_atv", "variants": 3, "runs": 12}, curves, table)
    assert (out / "heat_curves.csv").is_file() and (out / "heat_curves.png").is_file()
    assert (out / "variants.csv").is_file()
    for name in ("findings.csv", "tornado.csv", "flips.csv", "explanations.json",
                 "sensitivity.json"):  # fmt: skip
        assert (out / name).is_file(), name
    meta = json.loads((out / "sensitivity.json").read_text())
    assert (
        (out / "flip_summary.csv").is_file()
        and meta["figures"]
        and all((out / f).is_file() for f in meta["figures"].values())
    )
    assert "exms2_hottest" in meta["figures"]
    parts = sensitivity_section(out, tmp_path / "report")
    text = "\n".join(parts)
    assert 'src="sensitivity/tornado_exms2_hottest.png"' in text
    tables = html_tables(text)
    expl = json.loads((out / "explanations.json").read_text())
    shown = [t for t in tables if t and "evidence" in t[0]]
    assert len(shown[0]) == len(expl) if expl else not shown


#: the findings the README says no documented reading reaches, under any profile
UNREACHED = [("exms2_11_110kw", "munson-slope-aux40"), ("exms1_vs_ems_destruction_poly", "munson"),
             ("exms1_vs_ems_destruction_poly", "munson-slope"),
             ("exms1_vs_ems_fuel_poly", "munson-slope-aux40")]  # fmt: skip


@pytest.mark.parametrize("profile", ["m_atv", "m_atv-paper", "m_atv-seiliger"])
def test_the_kept_studies_say_what_the_readme_says(profile):
    from pathlib import Path

    from agents.reports.sensitivity import NO_FLIP

    folder = Path(__file__).resolve().parents[1] / "agents" / "data" / "sensitivity" / profile
    frame = pd.read_csv(folder / "findings.csv")
    # every verdict is the criterion applied to the value, as the findings module does
    for r in frame.to_dict("records"):
        value = r["metric_value"]
        if isinstance(value, str):
            try:
                value = float(value)
            except ValueError:
                pass
        elif pd.isna(value):
            value = None
        assert r["verdict"] == holds(value, CLAIMS[r["finding"]].criterion), r
    expl = {(e["finding"], e["mission"]): e
            for e in json.loads((folder / "explanations.json").read_text())}  # fmt: skip
    for key in UNREACHED:
        assert expl[key]["evidence"] == NO_FLIP, key
    # ExMS 2 avoids low powers only where slow idling is made infeasible, if at all
    below = expl[("exms2_below_8kw", "munson-slope")]
    assert {r["parameter"] for r in below["readings"]} <= {"cool_wall_filtered"}
    # the generator's temperature on munson-slope agrees, and C_gen is what decides it
    base = frame[frame["variant"] == "base"].set_index(["finding", "mission"])
    assert bool(base.loc[("t_gen_below_40", "munson-slope"), "verdict"])
    flips = pd.read_csv(folder / "flips.csv")
    t_gen = flips[flips["finding"] == "t_gen_below_40"]
    assert "c_gen" in set(t_gen["parameter"])


KEPT = Path(__file__).resolve().parents[1] / "agents" / "data" / "sensitivity"


@pytest.mark.parametrize("profile", ["m_atv", "m_atv-paper", "m_atv-seiliger"])
def test_a_kept_study_reads_back_as_the_study_wrote_it(profile):
    from agents.reports.kept_study import read_findings_csv

    frame = read_findings_csv(KEPT / profile / "findings.csv")
    assert (frame.loc[frame["variant"] == "base", "parameter"] == "").all()
    assert frame["verdict"].dtype == bool and frame["measured"].dtype == bool
    # the flips of the frame read back are the kept ones, crossing for crossing
    flips = flip_table(tornado_table(frame))
    kept = pd.read_csv(KEPT / profile / "flips.csv")
    key = ["parameter", "finding", "mission"]
    assert flips[key].astype(str).values.tolist() == kept[key].astype(str).values.tolist()
    assert list(flips["verdict"]) == list(kept["verdict"])
    assert np.allclose(flips["crossing"].astype(float), kept["crossing"].astype(float),
                       equal_nan=True)  # fmt: skip


def _write_index(out, studies):
    from agents.evaluate import RESULT_COLUMNS
    from agents.reports.paper import ProfileResults, write_index

    first = ProfileResults(name="m_atv", folder=out, vehicle=pd.DataFrame(), mission_stats={},
                           fits={}, summaries={})  # fmt: skip
    page = write_index(out, grid="quick", horizon_s=None, profiles=[first], found=[],
                       evaluation=pd.DataFrame(columns=list(RESULT_COLUMNS)),
                       machine={"cpu": "cpu", "cores": 2}, wall_s=1.0,
                       studies=studies)  # fmt: skip
    return page.read_text(encoding="utf-8")


def _kept_copy(tmp_path, profile, **meta):
    """A copy of the kept study of ``profile``, its ``sensitivity.json`` updated by ``meta``."""
    import shutil

    folder = tmp_path / "kept" / profile
    shutil.copytree(KEPT / profile, folder)
    data = json.loads((folder / "sensitivity.json").read_text())
    (folder / "sensitivity.json").write_text(json.dumps({**data, **meta}))
    return folder, data


def test_the_report_shows_the_kept_study_with_its_charts_in_its_own_folder(tmp_path, html_tables):
    import re

    from agents.reports.kept_study import KeptStudy, read_findings_csv

    folder, meta = _kept_copy(tmp_path, "m_atv")
    out = tmp_path / "report"
    study = KeptStudy("m_atv", folder, meta["config_digest"], meta["model_version"])
    text = _write_index(out, [study])
    assert "<h2>Sensitivity of the findings: m_atv</h2>" in text
    # measured on the report's own configuration and model code: shown as current
    assert "of another model" not in text and "not the model code&#x27;s version" not in text
    tables = html_tables(text)
    summary = next(t for t in tables if t and list(t[0]) == ["parameter", "flips"])
    kept = pd.read_csv(folder / "flip_summary.csv")
    assert [r["parameter"] for r in summary] == list(kept["parameter"])
    flips = next(t for t in tables if t and "crossing" in t[0])
    assert len(flips) == len(pd.read_csv(folder / "flips.csv"))
    expl = next(t for t in tables if t and "evidence" in t[0])
    assert len(expl) == len(json.loads((folder / "explanations.json").read_text()))
    # a tornado chart per finding with a numeric metric, every one a file in the report
    frame = read_findings_csv(folder / "findings.csv")
    numeric = {f for f, v in zip(frame["finding"], frame["metric_value"], strict=True)
               if isinstance(v, float)}  # fmt: skip
    srcs = re.findall(r'<img src="([^"]+)"', text)
    charts = [s for s in srcs if "tornado_" in s]
    assert {s.rsplit("tornado_", 1)[1][:-4] for s in charts} == numeric
    for src in charts:
        path = (out / src).resolve()
        assert path.is_file() and path.is_relative_to(out.resolve()), src
    assert "exms1_solved" not in numeric and len(charts) == len(numeric)
    # a study that does not record the model code it ran on is shown with that caveat
    older = {k: v for k, v in meta.items() if k != "model_version"}
    (folder / "sensitivity.json").write_text(json.dumps(older))
    again = _write_index(out, [study])
    assert "not the model code&#x27;s version" in again and "of another model" not in again
    assert "<h2>Sensitivity of the findings: m_atv</h2>" in again


@pytest.mark.parametrize("changed", [{"config_digest": "0123456789abcdef"},
                                     {"model_version": "older-model"}])  # fmt: skip
def test_a_kept_study_of_another_model_is_not_shown_as_current(tmp_path, html_tables, changed):
    from agents.reports.kept_study import KeptStudy

    folder, meta = _kept_copy(tmp_path, "m_atv-paper", **changed)
    out = tmp_path / "report"
    (out / "sensitivity" / "m_atv-paper").mkdir(parents=True)  # an earlier run's copy
    study = KeptStudy("m_atv-paper", folder, meta["config_digest"], "model-now")
    text = _write_index(out, [study])
    section = text.split("<h2>Sensitivity of the findings: m_atv-paper</h2>")[1]
    assert "The kept study is of another model" in section
    assert next(iter(changed.values())) in section
    assert "exms sensitivity --out" in section and "--vehicle m_atv-paper" in section
    # none of its numbers: no table of flips, no chart, and no copy left in the report
    assert not any(t and ("flips" in t[0] or "crossing" in t[0]) for t in html_tables(text))
    assert "tornado_" not in text and not (out / "sensitivity" / "m_atv-paper").exists()


def test_a_profile_without_a_kept_study_says_how_to_make_one(tmp_path):
    from agents.reports.kept_study import KeptStudy

    study = KeptStudy("my-truck", tmp_path / "none", "abc", "model-now")
    text = _write_index(tmp_path / "report", [study])
    section = text.split("<h2>Sensitivity of the findings: my-truck</h2>")[1]
    assert "No sensitivity study of my-truck is kept" in section
    assert "--vehicle my-truck" in section


def test_a_finding_without_a_value_is_a_row_not_measured():
    from agents.reports.findings import Finding
    from agents.sensitivity import findings_frame

    study = parse_study(_study())
    base, variant = expand_study(study)
    fid = "exms1_vs_ems_destruction_poly"
    found = {base.name: [Finding(fid, "munson", -0.5)],
             variant.name: [Finding(fid, "munson", None, detail="not evaluable")]}  # fmt: skip
    frame = findings_frame(study, [base, variant], found).set_index("variant")
    assert frame.loc["base", "measured"] and frame.loc["base", "verdict"]
    mine = frame.loc[variant.name]
    assert not mine["measured"] and pd.isna(mine["metric_value"]) and not mine["verdict"]
    (flip,) = tornado_table(frame.reset_index()).to_dict("records")
    assert flip["flips"] and flip["delta"] is None
