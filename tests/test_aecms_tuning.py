"""The A-ECMS tuning: its stage-3 choice, and a small run of all three stages that writes a
config file A-ECMS reads back."""

from __future__ import annotations

import numpy as np
import pytest

from agents.aecms_tuning import RunScore, choose_thermal, tune_aecms, write_aecms_config
from agents.policies.ecms import AECMS_PARAMS, load_aecms_params
from agents.policies.interface import PolicyError
from tests.test_ecms import _short_cycle


def _table(rows):
    return [{m: RunScore(j, 0.6, n) for m, (j, n) in row.items()} for row in rows]


def test_stage_3_puts_feasibility_before_cost():
    table = _table([
        {"cool": (10.0, 0), "hot": (20.0, 30)},  # the term off
        {"cool": (9.0, 0), "hot": (19.0, 5)},  # cheaper, but not feasible
        {"cool": (10.5, 0), "hot": (21.0, 0)},  # dearer, feasible
        {"cool": (10.2, 0), "hot": (20.5, 0)},  # feasible and cheaper still
    ])  # fmt: skip
    i, inf, rel, left = choose_thermal(table)
    assert (i, inf, left) == (3, 0, [])
    assert rel == pytest.approx(np.mean([10.2 / 10.0, 20.5 / 20.0]))


def test_stage_3_leaves_out_a_mission_no_candidate_makes_feasible():
    table = _table([
        {"cool": (10.0, 0), "hopeless": (20.0, 300)},
        {"cool": (10.5, 0), "hopeless": (21.0, 200)},  # fewer violations, dearer where it counts
    ])  # fmt: skip
    i, inf, rel, left = choose_thermal(table)
    assert (i, inf, rel, left) == (0, 0, 1.0, ["hopeless"])


def test_stage_3_keeps_the_term_off_on_a_tie():
    table = _table([{"cool": (10.0, 0)}, {"cool": (10.0, 0)}])
    assert choose_thermal(table)[0] == 0


@pytest.fixture(scope="module")
def cycle(tmp_path_factory):
    return _short_cycle(tmp_path_factory.mktemp("cycle"))


def test_a_small_tuning_writes_a_config_that_aecms_reads(cycle, tmp_path, monkeypatch):
    import agents.aecms_tuning as tuning

    # nothing kept from an earlier run (the maps' cache stays the shared one)
    monkeypatch.setattr(tuning, "cache_dir", lambda: tmp_path / "cache")
    grids = {"mission": cycle, "thermal_missions": [cycle], "kp_grid": (1.0, 5.0),
             "ki_grid": (0.0, 0.01), "kappa_grid": (10.0,), "margin_grid": (40.0,),
             "carry_grid": (1.0,)}  # fmt: skip
    out = tmp_path / "aecms.yaml"
    lines: list[str] = []
    entries = tune_aecms(["fuel"], out, progress=lines.append, **grids)
    p = load_aecms_params("fuel", out)
    assert set(p) == set(AECMS_PARAMS)
    assert p["kp"] in (1.0, 5.0) and p["ki_per_s"] in (0.0, 0.01)
    # the short cycle keeps the generator cool: the term never acts, a tie, kept off
    assert p["kappa_heat"] == 0.0
    assert {k: v["value"] for k, v in entries["fuel"].items()} == p
    text = out.read_text()
    assert "stage 1: ECMS bisection" in text and "stage 2: grid kp x ki" in text
    assert "stage 3" in text and "the term off" in text
    assert len(lines) == 3 and lines[0].startswith("fuel: s0 = ")
    # the same entries give the same file
    again = write_aecms_config(entries, tmp_path / "again.yaml")
    assert again.read_text() == text


def test_tuning_refuses_an_empty_grid_and_an_unknown_objective(tmp_path):
    with pytest.raises(PolicyError, match="the kp grid is empty"):
        tune_aecms(["fuel"], tmp_path / "a.yaml", kp_grid=())
    with pytest.raises(ValueError, match="no objective"):
        tune_aecms([], tmp_path / "a.yaml")
    with pytest.raises(ValueError, match="fuell"):
        tune_aecms(["fuell"], tmp_path / "a.yaml")
    assert not (tmp_path / "a.yaml").exists()


def test_the_tuning_command_refuses_an_unknown_objective_in_one_line(tmp_path):
    from typer.testing import CliRunner

    from agents.cli import app

    out = tmp_path / "aecms.yaml"
    res = CliRunner().invoke(app, ["tune-aecms", "--objectives", "fuell", "--out", str(out)])
    assert res.exit_code == 2, res.output
    assert "error:" in res.output and "fuell" in res.output and "Traceback" not in res.output
    assert not out.exists()


def test_an_interrupted_tuning_resumes_at_the_next_objective(cycle, tmp_path, monkeypatch):
    """Each objective's tuning is kept as it ends: a rerun after an interrupt tunes only
    what is missing and reads the rest back; other grids, or a damaged file, tune again."""
    import agents.aecms_tuning as tuning

    monkeypatch.setattr(tuning, "cache_dir", lambda: tmp_path / "cache")
    grids = {"mission": cycle, "thermal_missions": [cycle], "kp_grid": (1.0,),
             "ki_grid": (0.0,), "kappa_grid": (10.0,), "margin_grid": (40.0,),
             "carry_grid": (1.0,)}  # fmt: skip
    real = tuning.tune_objective
    tuned: list[str] = []
    interrupt = {"after": 1}  # tunings done before the interrupt; None: none

    def counted(name, **kw):
        if len(tuned) == interrupt["after"]:
            raise KeyboardInterrupt
        tuned.append(name)
        return real(name, **kw)

    monkeypatch.setattr(tuning, "tune_objective", counted)
    out = tmp_path / "aecms.yaml"
    with pytest.raises(KeyboardInterrupt):
        tune_aecms(["fuel", "heat_exergy"], out, **grids)
    assert not out.exists() and tuned == ["fuel"]

    # the rerun tunes only the objective the interrupt stopped, and reads the other back
    interrupt["after"] = None
    lines: list[str] = []
    entries = tune_aecms(["fuel", "heat_exergy"], out, progress=lines.append, **grids)
    assert tuned == ["fuel", "heat_exergy"]
    assert lines[0].startswith("fuel: kept from an earlier call")
    assert load_aecms_params("fuel", out) == {k: v["value"] for k, v in entries["fuel"].items()}
    # other grids are another tuning; a damaged kept result is tuned again
    tune_aecms(["fuel"], tmp_path / "b.yaml", **{**grids, "kp_grid": (2.0,)})
    assert tuned[-1] == "fuel" and load_aecms_params("fuel", tmp_path / "b.yaml")["kp"] == 2.0
    kept = tuning._done_file("fuel", grids)
    assert kept.is_file()
    kept.write_text("{")
    tune_aecms(["fuel"], tmp_path / "c.yaml", **grids)
    assert tuned[-1] == "fuel" and len(tuned) == 4
