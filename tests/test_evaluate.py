"""The evaluator: DP reference replayed in the environment, results.csv, figures, report."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from agents.evaluate import RESULT_COLUMNS, dp_reference, evaluate, make_policy
from agents.policies.interface import PolicyError


def test_evaluate_writes_results_figures_and_report(short_case, monkeypatch):
    monkeypatch.setattr("agents.evaluate_runs._cache_dir", lambda: short_case / "cache" / "dp")
    out = short_case / "out"
    df = evaluate(["dp", "power_follower", "aecms"], [str(short_case / "short.csv")], ["fuel"], out,
                  grid=str(short_case / "grid.yaml"), progress=False)  # fmt: skip
    assert tuple(df.columns) == RESULT_COLUMNS
    assert set(df.policy) == {"dp", "power_follower", "aecms"}
    dp = df[df.policy == "dp"].iloc[0]
    assert abs(dp.soc_final - 0.6) <= 0.001 + 1e-9
    assert dp.infeasible_steps == 0 and (df.infeasible_steps >= 0).all()
    # every corrected value and gap, recomputed from the row's own totals and SOC_f with the
    # charge-sustaining equivalence (kg for fuel)
    from exms_gym.powertrain import Powertrain
    from exms_gym.soc_correction import SocCorrection

    corr = SocCorrection.from_powertrain(Powertrain(objective="fuel"))
    want = df.objective_value + corr.cost(df.soc_final.to_numpy(), 0.6)
    np.testing.assert_allclose(df.objective_value_soc_corrected, want, rtol=1e-12)
    j_dp = dp.objective_value_soc_corrected
    np.testing.assert_allclose(df.gap_to_dp_pct, 100 * (want - j_dp) / j_dp, rtol=1e-9, atol=1e-12)
    # objective_value is the fuel for the fuel objective, through the polynomial fit of
    # the running cost (costs="poly") where fuel_kg is the table's: close, not equal
    assert np.allclose(df.objective_value, df.fuel_kg, rtol=0.03)
    on_disk = pd.read_csv(out / "results.csv")
    assert list(on_disk.columns) == list(RESULT_COLUMNS) and len(on_disk) == 3
    assert (out / "report.html").is_file()
    assert "SOC correction" in (out / "report.html").read_text()
    assert (out / "figures" / "short_fuel.png").is_file()
    # the DP is cached: the second call does not solve again
    from exms_gym.powertrain import Powertrain

    ref = dp_reference(Powertrain(objective="fuel"), str(short_case / "short.csv"),
                       grid=str(short_case / "grid.yaml"))  # fmt: skip
    assert ref.cached
    assert ref.soc_corrected * 1.0 == pytest.approx(dp.objective_value_soc_corrected, rel=1e-12)
    # a changed DP solver source is another key: solved again, to the same optimum
    monkeypatch.setattr("dp_benchmark.source.source_digest", lambda: "another solver")
    again = dp_reference(Powertrain(objective="fuel"), str(short_case / "short.csv"),
                         grid=str(short_case / "grid.yaml"))  # fmt: skip
    assert not again.cached
    assert again.soc_corrected == ref.soc_corrected


def test_unknown_policy_is_refused(short_case):
    from exms_gym.powertrain import Powertrain

    with pytest.raises(PolicyError, match="unknown policy"):
        make_policy("nope", Powertrain(objective="fuel"), str(short_case / "short.csv"))


def test_steps_without_a_feasible_command_are_counted(tmp_path):
    from agents.policies.rollout import make_env, simulate
    from agents.policies.rule_based import PowerFollower
    from exms_gym.powertrain import Powertrain

    # a ramp to 19.5 m/s, then 3 s at 1 m/s²: about 330 kW asked of the bus, more than the
    # genset (237 kW) and the battery (about 57 kW) give together, within the motors' reach
    t = np.arange(46.0)
    v = np.minimum(0.5 * t, 19.5) + np.clip(t - 40.0, 0.0, 3.0)
    pd.DataFrame({"time_s": t, "speed_mps": v, "grade": 0.0, "aux_power_w": 0.0}).to_csv(
        tmp_path / "peak.csv", index=False
    )
    pt = Powertrain(objective="fuel")
    tr = simulate(PowerFollower(pt), make_env(pt, str(tmp_path / "peak.csv")))
    assert tr.extra["unsustainable_steps"] >= 1


USER_POLICIES = '''
import numpy as np
from agents.policies.interface import Policy


def soc_keeper(inp):
    """Genset at its top above 1 % of SOC deficit, off above the start."""
    return np.array([1.0 if inp.soc < 0.59 else -1.0], dtype=np.float32)


class Halfway(Policy):
    name = "halfway"

    def __init__(self, pt):
        self.pt = pt

    def act(self, inp):
        return np.zeros(1, dtype=np.float32)


NOT_A_POLICY = 3
'''


def test_each_run_reports_its_charge_its_time_and_its_reference(short_case, monkeypatch, tmp_path):
    """SOC deviation and the 0.02 charge-sustaining flag from the run's own SOC, the
    policy's time per step, and the reference grid's stored error where there is one."""
    import json

    from agents.reference_errors import grid_key
    from exms_gym.config import load_vehicle_config
    from exms_gym.maps import model_version

    monkeypatch.setattr("agents.evaluate_runs._cache_dir", lambda: short_case / "cache" / "dp")
    grid = str(short_case / "grid.yaml")  # the grid the stored error was measured on
    stored = tmp_path / "reference_error.json"
    stored.write_text(json.dumps({
        "config_digest": load_vehicle_config().digest(), "model_version": model_version(),
        "grid": grid_key(grid),
        "errors": [{"mission": "short", "objective": "fuel", "error_pct": -0.042}],
    }))  # fmt: skip
    monkeypatch.setattr("agents.reference_errors.REFERENCE_ERRORS", stored)
    lines: list[str] = []
    monkeypatch.setattr("builtins.print", lambda *a, **k: lines.append(" ".join(map(str, a))))
    df = evaluate(["dp", "thermostat", "power_follower"], [str(short_case / "short.csv")], ["fuel"],
                  tmp_path / "out", grid=grid, figures=False)  # fmt: skip
    np.testing.assert_allclose(df.soc_deviation, df.soc_final - 0.6, atol=1e-12)
    assert list(df.charge_sustaining) == list(np.abs(df.soc_final - 0.6) <= 0.02)
    assert (df.ms_per_step > 0).all() and np.isfinite(df.ms_per_step).all()
    assert (df.dp_reference_error_pct == 0.042).all()
    assert any("(reference ±0.04 %)" in x and "thermostat" in x for x in lines)
    # a grid of other values has no stored error, even under the measured grid's name
    other_grid = tmp_path / "grid.yaml"
    other_grid.write_text("d_soc: 0.004\nd_temp_c: 5.0\nd_p_batt_w: 2000.0\n")
    other = evaluate(["dp"], [str(short_case / "short.csv")], ["fuel"], tmp_path / "out2",
                     grid=str(other_grid), figures=False, progress=False)  # fmt: skip
    assert other.dp_reference_error_pct.isna().all()


def test_a_run_that_drifts_from_its_charge_is_flagged(short_case, tmp_path, monkeypatch):
    (tmp_path / "mine.py").write_text(USER_POLICIES)
    monkeypatch.chdir(tmp_path)
    lines: list[str] = []
    monkeypatch.setattr("builtins.print", lambda *a, **k: lines.append(" ".join(map(str, a))))
    df = evaluate(["mine.py:Halfway"], [str(short_case / "short.csv")], ["fuel"], tmp_path / "o",
                  figures=False)  # fmt: skip
    row = df.iloc[0]  # the genset at half its span charges ~100 kW into the pack for 2 min
    assert row.policy == "halfway" and row.soc_deviation > 0.1
    assert not row.charge_sustaining
    assert any("NOT charge-sustaining (SOC_f - SOC_0 = +0." in x for x in lines)


def test_a_users_own_policy_runs_beside_the_shipped_ones(short_case, tmp_path, monkeypatch):
    monkeypatch.setattr("agents.evaluate_runs._cache_dir", lambda: short_case / "cache" / "dp")
    (tmp_path / "mine.py").write_text(USER_POLICIES)
    file = str(tmp_path / "mine.py")
    df = evaluate(["dp", f"{file}:soc_keeper", f"{file}:Halfway"], [str(short_case / "short.csv")],
                  ["fuel"], tmp_path / "out", grid=str(short_case / "grid.yaml"), figures=False,
                  progress=False)  # fmt: skip
    assert list(df.policy) == ["dp", "soc_keeper", "halfway"]
    assert np.isfinite(df.gap_to_dp_pct).all() and (df.gap_to_dp_pct > -0.5).all()
    # the callable's actions are its own: the genset at its top wherever SOC < 0.59
    from agents.policies.user import load_user_policy
    from exms_gym.powertrain import Powertrain

    pol = load_user_policy(f"{file}:soc_keeper", Powertrain(objective="fuel"))
    from agents.policies.interface import PolicyInput

    assert pol.act(PolicyInput(0, 0.0, 0.55, 25.0, 1e4))[0] == 1.0
    assert pol.act(PolicyInput(0, 0.0, 0.65, 25.0, 1e4))[0] == -1.0


ERRING_POLICIES = """
import numpy as np
from agents.policies.interface import Policy


def late_bug(inp):
    if inp.k == 3:
        return {}["gain"]
    return 0.0


def gives_none(inp):
    return None


def gives_text(inp):
    return "full"


def gives_two(inp):
    return [0.1, 0.2]


def too_far(inp):
    return 1.5


class NoBuild(Policy):
    def __init__(self, pt):
        raise RuntimeError("needs a map file")

    def act(self, inp):
        return 0.0


class NoReset(Policy):
    def __init__(self, pt):
        pass

    def reset(self, *, seed=None):
        self.k = 1 / 0

    def act(self, inp):
        return 0.0
"""


@pytest.mark.parametrize(
    ("name", "said"),
    [
        ("late_bug", ["erring.py:late_bug raised KeyError", "at step 3",
                      "erring.py, line <return {}[>, in late_bug"]),
        ("gives_none", ["gives_none: returned None at step 0"]),
        ("gives_text", ["gives_text: action 'full' at step 0 is not a number"]),
        ("gives_two", ["gives_two: action of 2 values at step 0"]),
        ("too_far", ["too_far: action [1.5] at step 0 is outside [-1, 1]"]),
        ("NoBuild", ["erring.py:NoBuild raised RuntimeError: needs a map file when built",
                     "erring.py, line <raise RuntimeError>, in __init__"]),
        ("NoReset", ["erring.py:NoReset raised ZeroDivisionError", "on reset",
                     "erring.py, line <self.k = 1 / 0>, in reset"]),
    ],
)  # fmt: skip
def test_a_users_policy_that_errs_is_stopped_naming_the_step_and_its_line(
    short_case, tmp_path, name, said
):
    """The user's own code, not the bench, is what failed: the message says which line."""
    from agents.policies.rollout import make_env, simulate
    from agents.policies.user import load_user_policy
    from exms_gym.powertrain import Powertrain

    (tmp_path / "erring.py").write_text(ERRING_POLICIES)
    pt = Powertrain(objective="fuel")
    with pytest.raises(PolicyError) as err:
        simulate(load_user_policy(f"{tmp_path}/erring.py:{name}", pt),
                 make_env(pt, str(short_case / "short.csv")))  # fmt: skip
    lines = ERRING_POLICIES.splitlines()
    for text in said:
        if "line <" in text:  # the number of the file's line that holds <code>
            code = text[text.index("<") + 1 : text.index(">")]
            at = next(i for i, line in enumerate(lines, 1) if code in line)
            text = text.replace(f"<{code}>", str(at))
        assert text in str(err.value), str(err.value)


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        ("{dir}/nope.py:f", "no policy file"),
        ("{dir}/mine.py:missing", "has no 'missing'"),
        ("{dir}/mine.py:NOT_A_POLICY", "neither a Policy subclass nor a callable"),
        ("{dir}/broken.py:f", "importing it failed: ZeroDivisionError"),
        ("no_such_module_anywhere:f", "no policy module"),
    ],
)
def test_a_bad_user_policy_is_refused_with_what_is_wrong(tmp_path, spec, match):
    from agents.policies.user import load_user_policy
    from exms_gym.powertrain import Powertrain

    (tmp_path / "mine.py").write_text(USER_POLICIES)
    (tmp_path / "broken.py").write_text("x = 1 / 0\n")
    with pytest.raises(PolicyError, match=match):
        load_user_policy(spec.format(dir=tmp_path), Powertrain(objective="fuel"))


def test_a_runs_progress_line_says_its_gap_only_where_there_is_a_reference():
    from agents.evaluate import _progress_line

    row = {"mission": "munson", "objective": "fuel", "policy": "aecms",
           "objective_value_soc_corrected": 1.8851, "gap_to_dp_pct": 0.0312,
           "dp_reference_error_pct": 0.0101, "ms_per_step": 0.21, "charge_sustaining": True,
           "soc_deviation": 0.004, "infeasible_steps": 0}  # fmt: skip
    line = _progress_line(row)
    assert "1.8851, gap +0.03 % (reference ±0.01 %), 0.21 ms/step" in line
    assert "NOT" not in line and "infeasible" not in line
    alone = _progress_line({**row, "gap_to_dp_pct": float("nan"), "charge_sustaining": False,
                            "soc_deviation": 0.034, "infeasible_steps": 2})  # fmt: skip
    assert "nan" not in alone and "no gap (no DP reference)" in alone
    assert "NOT charge-sustaining (SOC_f - SOC_0 = +0.034); 2 infeasible steps" in alone
