"""The evaluator: DP reference replayed in the environment, results.csv, figures, report."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from agents.evaluate import RESULT_COLUMNS, dp_reference, evaluate, make_policy
from agents.policies.interface import PolicyError


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    folder = tmp_path_factory.mktemp("eval")
    t = np.arange(121.0)
    v = 10.0 * np.clip(np.minimum(t / 15.0, (120.0 - t) / 15.0), 0.0, 1.0)
    pd.DataFrame({"time_s": t, "speed_mps": v, "grade": 0.03 * np.sin(t / 20.0)}).to_csv(
        folder / "short.csv", index=False
    )
    (folder / "grid.yaml").write_text("d_soc: 0.002\nd_temp_c: 5.0\nd_p_batt_w: 2000.0\n")
    return folder


def test_evaluate_writes_results_figures_and_report(setup, monkeypatch):
    monkeypatch.setattr("agents.evaluate._cache_dir", lambda: setup / "cache" / "dp")
    out = setup / "out"
    df = evaluate(["dp", "power_follower", "aecms"], [str(setup / "short.csv")], ["fuel"], out,
                  grid=str(setup / "grid.yaml"), progress=False)  # fmt: skip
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

    ref = dp_reference(Powertrain(objective="fuel"), str(setup / "short.csv"),
                       grid=str(setup / "grid.yaml"))  # fmt: skip
    assert ref.cached
    assert ref.soc_corrected * 1.0 == pytest.approx(dp.objective_value_soc_corrected, rel=1e-12)
    # a changed DP solver source is another key: solved again, to the same optimum
    monkeypatch.setattr("dp_benchmark.source.source_digest", lambda: "another solver")
    again = dp_reference(Powertrain(objective="fuel"), str(setup / "short.csv"),
                         grid=str(setup / "grid.yaml"))  # fmt: skip
    assert not again.cached
    assert again.soc_corrected == ref.soc_corrected


def test_unknown_policy_is_refused(setup):
    from exms_gym.powertrain import Powertrain

    with pytest.raises(PolicyError, match="unknown policy"):
        make_policy("nope", Powertrain(objective="fuel"), str(setup / "short.csv"))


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
