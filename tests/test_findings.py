import copy

import numpy as np
import pandas as pd

from agents.reports.findings import findings, findings_table


def _summaries():
    base = {
        "fuel": dict(fuel_kg=10.0, exergy_destruction_mj=300.0, heat_exergy_mj=100.0, t_gen_max_c=30.0),
        "exergy_destruction": dict(fuel_kg=10.02, exergy_destruction_mj=298.0, heat_exergy_mj=101.0, t_gen_max_c=30.5),
        "heat_exergy": dict(fuel_kg=11.5, exergy_destruction_mj=350.0, heat_exergy_mj=80.0, t_gen_max_c=35.0),
    }  # fmt: skip
    return {("munson-slope", k): v for k, v in base.items()}


def _traj(p_gen):
    return {("munson-slope", "heat_exergy"): pd.DataFrame({"p_gen_w": np.asarray(p_gen)})}


def test_verdicts_follow_the_numbers():
    s = _summaries()
    table = findings_table(findings(s, _traj([20e3, 30e3, 9e3])))
    assert len(table) == 8
    assert (table["direction agrees"] == "yes").all(), table

    worse = copy.deepcopy(s)
    worse[("munson-slope", "heat_exergy")]["heat_exergy_mj"] = 120.0  # more heat than EMS
    worse[("munson-slope", "exergy_destruction")]["fuel_kg"] = 10.5  # +5 % fuel
    worse[("munson-slope", "fuel")]["t_gen_max_c"] = 45.0
    table = findings_table(findings(worse, _traj([1e3, 2e3, 9e3])))
    verdict = dict(zip(table["finding"], table["direction agrees"], strict=True))
    assert verdict["ExMS 2 vs EMS: heat exergy"] == "no"
    assert verdict["ExMS 1 vs EMS: fuel"] == "no"
    assert verdict["ExMS 2 gives the highest generator temperature"] == "no"
    assert verdict["no strategy exceeds 40 °C"] == "no"
    assert verdict["ExMS 2 avoids P_gen below 8 kW"] == "no"
    assert verdict["ExMS 2 vs EMS: fuel"] == "yes"


def test_missing_objectives_give_no_finding():
    s = _summaries()
    del s[("munson-slope", "fuel")]
    assert findings(s, {}) == []


def test_without_exms1_the_exms2_findings_remain():
    s = _summaries()
    del s[("munson-slope", "exergy_destruction")]
    claims = [f.claim for f in findings(s, {})]
    assert "ExMS 2 vs EMS: heat exergy" in claims
    assert not any(c.startswith("ExMS 1") for c in claims)


def test_raw_table_results_give_their_own_exms1_findings():
    s = _summaries()
    s[("munson-slope", "fuel_table")] = dict(s[("munson-slope", "fuel")])
    s[("munson-slope", "exergy_destruction_table")] = dict(
        s[("munson-slope", "exergy_destruction")], fuel_kg=10.8, exergy_destruction_mj=290.0
    )
    verdict = {f.claim: f.agrees for f in findings(s, {})}
    assert verdict["ExMS 1 vs EMS, raw-table costs: fuel"] is False  # +8 %
    assert verdict["ExMS 1 vs EMS, raw-table costs: exergy destruction"] is True  # -3.3 %
    assert verdict["ExMS 1 vs EMS: fuel"] is True  # the polynomial results stay as they are
