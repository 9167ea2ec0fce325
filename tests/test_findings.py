import copy
import html
import json
import math
import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from agents.reports.findings import (
    CLAIMS,
    ROW_KEYS,
    findings,
    findings_rows,
    findings_table,
    holds,
    map_findings,
    read_findings,
    write_findings,
)

ROOT = Path(__file__).resolve().parents[1]
PUBLISHED = ROOT / "docs" / "results" / "findings.json"


def _summaries(mission="munson-slope"):
    base = {
        "fuel": dict(fuel_kg=10.0, exergy_destruction_mj=300.0, heat_exergy_mj=100.0, t_gen_max_c=30.0),
        "exergy_destruction": dict(fuel_kg=10.02, exergy_destruction_mj=298.0, heat_exergy_mj=101.0, t_gen_max_c=30.5),
        "heat_exergy": dict(fuel_kg=11.5, exergy_destruction_mj=350.0, heat_exergy_mj=80.0, t_gen_max_c=35.0),
    }  # fmt: skip
    return {(mission, k): v for k, v in base.items()}


def _traj(p_gen, mission="munson-slope"):
    return {(mission, "heat_exergy"): pd.DataFrame({"p_gen_w": np.asarray(p_gen)})}


def _rows(found, profile="m_atv"):
    return findings_rows(found, profile=profile, config_digest="abc", grid="quick", horizon_s=None)


def _by_id(found):
    return {(f.finding, f.mission): f for f in found}


@pytest.mark.parametrize(
    ("value", "criterion", "verdict"),
    [(0.5, {"op": "<=", "value": 0.5}, True), (0.5001, {"op": "<=", "value": 0.5}, False),
     (0.0, {"op": "<", "value": 0.0}, False), (-1e-9, {"op": "<", "value": 0.0}, True),
     (13.0, {"op": ">=", "value": 13.0}, True), (12.99, {"op": ">=", "value": 13.0}, False),
     (0.1, {"op": ">", "value": 0.0}, True), ("solved", {"op": "==", "value": "solved"}, True),
     ("refused", {"op": "==", "value": "solved"}, False), (None, {"op": "<=", "value": 5.0}, False),
     (float("nan"), {"op": ">", "value": 0.0}, False), (1.0, {"op": "==", "value": "1.0"}, False)],
)  # fmt: skip
def test_the_predicate(value, criterion, verdict):
    assert holds(value, criterion) is verdict


def test_an_unknown_op_is_refused():
    with pytest.raises(ValueError, match="unknown criterion op"):
        holds(1.0, {"op": "~", "value": 1.0})


def test_the_criteria_are_the_papers_claims():
    want = {
        "exms1_vs_ems_fuel": ("<=", 0.5), "exms1_vs_ems_fuel_poly": ("<=", 0.5),
        "exms1_vs_ems_destruction": ("<", 0.0), "exms1_vs_ems_destruction_poly": ("<", 0.0),
        "exms1_solved": ("==", "solved"), "exms2_vs_ems_heat": ("<=", -19.0),
        "exms2_vs_ems_fuel": (">=", 13.0), "exms2_vs_ems_destruction": (">=", 14.0),
        "heat_line_faster": (">", 0.0), "heat_eng_above_heat_gen": (">", 0.0),
        "exms2_hottest": (">", 0.0), "t_gen_below_40": ("<", 40.0),
        "exms2_below_8kw": ("<=", 5.0), "exms2_11_110kw": ("<=", 5.0),
    }  # fmt: skip
    for fid, (op, value) in want.items():
        assert CLAIMS[fid].criterion == {"op": op, "value": value}, fid
        assert CLAIMS[fid].finding == fid


def test_every_verdict_is_the_predicate_of_its_value():
    found = findings(_summaries(), _traj([20e3, 30e3, 9e3]))
    rows = _rows(found)
    assert len(rows) == 9 and all(list(r)[: len(ROW_KEYS)] == list(ROW_KEYS) for r in rows)
    for r in rows:
        assert r["verdict"] is holds(r["value"], r["criterion"])
        assert r["criterion"] == CLAIMS[r["finding"]].criterion
    verdict = {r["finding"]: r["verdict"] for r in rows}
    assert verdict["exms1_vs_ems_fuel"] and verdict["exms1_vs_ems_destruction"]  # +0.2, -0.7 %
    assert verdict["exms2_vs_ems_heat"] and verdict["exms2_vs_ems_fuel"]  # -20 %, +15 %
    assert verdict["exms2_vs_ems_destruction"]  # +16.7 %
    assert verdict["exms2_hottest"] and verdict["t_gen_below_40"] and verdict["exms2_below_8kw"]
    values = {r["finding"]: r["value"] for r in rows}
    assert values["exms2_vs_ems_heat"] == pytest.approx(-20.0)
    assert values["exms2_hottest"] == pytest.approx(4.5)
    assert values["exms1_solved"] == "solved"


@pytest.mark.parametrize(
    ("objective", "key", "value", "finding"),
    [("exergy_destruction", "fuel_kg", 10.06, "exms1_vs_ems_fuel"),  # +0.6 %
     ("exergy_destruction", "exergy_destruction_mj", 300.0, "exms1_vs_ems_destruction"),  # 0 %
     ("heat_exergy", "heat_exergy_mj", 82.0, "exms2_vs_ems_heat"),  # -18 %
     ("heat_exergy", "fuel_kg", 11.2, "exms2_vs_ems_fuel"),  # +12 %
     ("heat_exergy", "exergy_destruction_mj", 340.0, "exms2_vs_ems_destruction"),  # +13.3 %
     ("heat_exergy", "t_gen_max_c", 30.5, "exms2_hottest"),  # a tie with ExMS 1
     ("fuel", "t_gen_max_c", 40.0, "t_gen_below_40")],
)  # fmt: skip
def test_a_changed_number_flips_its_verdict(objective, key, value, finding):
    s = copy.deepcopy(_summaries())
    assert _by_id(findings(s, {}))[(finding, "munson-slope")].verdict
    s[("munson-slope", objective)][key] = value
    flipped = _by_id(findings(s, {}))
    assert not flipped[(finding, "munson-slope")].verdict
    before = _by_id(findings(_summaries(), {}))
    changed = {k[0] for k, f in before.items() if f.verdict != flipped[k].verdict}
    # a generator as hot as 40 °C under the EMS also makes the EMS the hottest
    assert changed == ({finding, "exms2_hottest"} if finding == "t_gen_below_40" else {finding})


def test_the_power_shares_follow_the_trajectory():
    assert _by_id(findings(_summaries(), _traj([20e3] * 19 + [7e3])))[
        ("exms2_below_8kw", "munson-slope")].value == pytest.approx(5.0)  # fmt: skip
    low = _by_id(findings(_summaries(), _traj([20e3] * 9 + [7e3])))[
        ("exms2_below_8kw", "munson-slope")
    ]
    assert low.value == pytest.approx(10.0) and not low.verdict
    aux = _by_id(findings(_summaries("munson-slope-aux40"),
                          _traj([5e3, 11e3, 50e3, 110e3, 120e3], "munson-slope-aux40")))  # fmt: skip
    assert aux[("exms2_11_110kw", "munson-slope-aux40")].value == pytest.approx(20.0)
    assert ("exms2_below_8kw", "munson-slope-aux40") not in aux


def test_missing_objectives_give_no_comparison():
    s = _summaries()
    del s[("munson-slope", "fuel")]
    ids = {f.finding for f in findings(s, {})}
    assert not any("vs_ems" in i for i in ids)
    s = _summaries()
    del s[("munson-slope", "exergy_destruction")]
    ids = {f.finding for f in findings(s, {})}
    assert "exms2_vs_ems_heat" in ids and not any(i.startswith("exms1") for i in ids)


def test_a_refused_exms1_is_a_finding_of_its_own():
    s = _summaries("munson-slope-aux40")
    del s[("munson-slope-aux40", "exergy_destruction")]
    failures = {("munson-slope-aux40", "exergy_destruction", "poly"): "infeasible"}
    (row,) = [r for r in _rows(findings(s, {}, failures)) if r["finding"] == "exms1_solved"]
    assert row["value"] == "refused" and row["verdict"] is False


def test_the_raw_table_and_polynomial_readings_give_their_own_findings():
    s = _summaries()
    s[("munson-slope", "fuel_table")] = dict(s[("munson-slope", "fuel")])
    s[("munson-slope", "exergy_destruction_table")] = dict(
        s[("munson-slope", "exergy_destruction")], fuel_kg=10.8, exergy_destruction_mj=290.0
    )
    s[("munson-slope", "fuel")]["poly"] = dict(fuel_kg=9.9, exergy_destruction_mj=280.0)
    s[("munson-slope", "exergy_destruction")]["poly"] = dict(
        fuel_kg=9.95, exergy_destruction_mj=285.0
    )
    f = _by_id(findings(s, {}))
    assert not f[("exms1_vs_ems_fuel_table", "munson-slope")].verdict  # +8 %
    assert f[("exms1_vs_ems_destruction_table", "munson-slope")].verdict  # -3.3 %
    assert f[("exms1_vs_ems_fuel", "munson-slope")].verdict  # the model's reading stays
    assert f[("exms1_vs_ems_fuel_poly", "munson-slope")].value == pytest.approx(100 * 0.05 / 9.9)
    assert not f[("exms1_vs_ems_destruction_poly", "munson-slope")].verdict  # +1.8 %


def _fake_maps(speed_heat, speed_fuel, eng_heat, gen_heat):
    lines = {}
    for obj, speed in (("fuel", speed_fuel), ("exergy_destruction", speed_fuel),
                       ("heat_exergy", speed_heat)):  # fmt: skip
        lines[obj] = {"speed_rpm": np.array([speed, speed]),
                      "eng_x_heat_w": np.array([eng_heat, [-5e3, -6e3]]),
                      "gen_x_heat_w": np.array([gen_heat, [-1e2, -2e2]])}  # fmt: skip
    return SimpleNamespace(line=lines.__getitem__)


def test_the_map_findings_follow_the_lines():
    maps = _fake_maps([1600.0, 2000.0], [1000.0, 1400.0], [-2.4e3, -3e3], [-1.5e3, -1e3])
    f = _by_id(map_findings(maps))
    assert f[("heat_line_faster", "maps")].value == pytest.approx(600.0)
    assert f[("heat_eng_above_heat_gen", "maps")].value == pytest.approx(0.9)
    assert all(x.verdict for x in f.values())
    maps = _fake_maps([900.0, 1000.0], [1000.0, 1400.0], [-1.2e3, -3e3], [-1.5e3, -1e3])
    assert not any(x.verdict for x in map_findings(maps))


def test_the_table_pivots_the_rows_by_profile():
    a = _rows(findings(_summaries(), _traj([20e3])), "m_atv")
    worse = _summaries()
    worse[("munson-slope", "heat_exergy")]["heat_exergy_mj"] = 90.0  # -10 %
    b = _rows(findings(worse, {}), "m_atv-paper")
    table = findings_table(a + b)
    assert list(table.columns) == ["finding", "claim", "metric", "mission", "paper", "test",
                                   "m_atv", "m_atv-paper"]  # fmt: skip
    assert len(table) == len(a)  # exms2_below_8kw only in m_atv
    row = table.set_index("finding").loc["exms2_vs_ems_heat"]
    assert row["m_atv"] == "-20.00 % ✓" and row["m_atv-paper"] == "-10.00 % ✗"
    assert row["test"] == "value ≤ -19.00 %" and row["paper"] == CLAIMS["exms2_vs_ems_heat"].paper
    assert table.set_index("finding").loc["exms2_below_8kw", "m_atv-paper"] == "—"
    assert table.set_index("finding").loc["exms1_solved", "m_atv"] == "solved ✓"


def test_findings_json_reads_back_and_a_hand_written_verdict_is_refused(tmp_path):
    rows = _rows(findings(_summaries(), _traj([20e3])))
    path = write_findings(tmp_path / "findings.json", rows)
    assert read_findings(path) == rows
    bad = json.loads(path.read_text())
    bad[0]["verdict"] = not bad[0]["verdict"]
    path.write_text(json.dumps(bad))
    with pytest.raises(ValueError, match="row 0 .* the verdict is not its value's"):
        read_findings(path)


def test_the_published_findings_hold_their_own_verdicts():
    rows = read_findings(PUBLISHED)  # refuses a verdict that is not its value's
    assert all(r["verdict"] is holds(r["value"], r["criterion"]) for r in rows)
    default = [r for r in rows if r["profile"] == "m_atv"]
    assert default and all(r["horizon_s"] is None for r in rows)  # whole missions
    assert {r["finding"] for r in default} >= set(CLAIMS) - {
        "exms1_vs_ems_fuel_table", "exms1_vs_ems_destruction_table"}  # fmt: skip
    for r in rows:
        assert r["criterion"] == CLAIMS[r["finding"]].criterion, r["finding"]


def _where_we_differ() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    start = text.index("## What `make reproduce` gives")
    section = text[start : text.index("\n## ", start + 1)]
    head = re.search(r"Where\s+we\s+differ", section)
    assert head, "the README's 'What make reproduce gives' has no 'Where we differ' list"
    items = section.index("\n- ", head.end())
    return section[head.start() : section.find("\n\n", items)]


def test_the_readme_names_every_disagreement_and_only_those():
    default = [r for r in read_findings(PUBLISHED) if r["profile"] == "m_atv"]
    failing: dict[str, set[str]] = {}
    for r in default:
        if not r["verdict"]:
            failing.setdefault(r["finding"], set()).add(r["mission"])
    items = re.findall(r"^- (.*(?:\n  .*)*)", _where_we_differ(), flags=re.M)
    named = {}
    for item in items:
        ids = re.findall(r"`([a-z0-9_]+)`", item)
        assert ids, f"a 'Where we differ' item names no finding: {item[:80]}"
        for fid in ids:
            named[fid] = item
    assert set(named) == set(failing), set(named) ^ set(failing)
    for fid, missions in failing.items():
        for m in missions:
            said = re.search(rf"(?<![\w-]){re.escape(m)}(?![\w-])", named[fid])
            assert said, f"{fid}: the README does not say it fails on {m}"


def _maps_with_a_negative_fit(line="fuel", quantity="exergy_destruction"):
    """Genset maps by hand: every running cost 1 + P_gen/10 kW along every line (its
    degree-1 fit exact), but ``quantity`` along the line of ``line``, whose least-squares
    line goes below zero at low power."""
    from exms_gym.maps import fit_costs
    from exms_gym.objectives import COST_COLUMN, OBJECTIVES

    p = np.array([0.0, 10e3, 20e3, 30e3])
    good = np.tile(1.0 + p / 10e3, (2, 1))
    bad = np.tile([1e-3, 1e-3, 1e-3, 10.0], (2, 1))
    with pytest.raises(RuntimeError, match="not positive"):
        fit_costs(p, bad, 1, 1.0)  # the fit the totals would read
    fits = {o: fit_costs(p, good, 1, 1.0) for o in OBJECTIVES}
    lines = {o: {COST_COLUMN[q]: bad if (o, q) == (line, quantity) else good for q in OBJECTIVES}
             for o in OBJECTIVES}  # fmt: skip
    return SimpleNamespace(p_gen_w=p, node_temp_c=np.array([25.0, 45.0]), p_gen_min_w=0.0,
                           p_gen_max_w=30e3, fits=fits, line=lines.__getitem__)  # fmt: skip


def _poly_summaries(maps):
    """The summaries of :func:`_summaries` with their polynomial totals along ``maps``."""
    from agents.reports.totals import poly_totals

    traj = pd.DataFrame({"p_gen_w": [0.0, 15e3, 30e3], "t_gen_c": [25.0, 35.0, 45.0]})
    s = _summaries()
    for (_, obj), summ in s.items():
        summ["poly"] = poly_totals(traj, maps, obj)
    return s


def test_a_polynomial_total_the_fit_cannot_give_is_nan_and_its_finding_not_evaluable():
    from agents.reports.findings import NOT_EVALUABLE_TEXT, evaluable
    from agents.reports.totals import NOT_EVALUABLE
    from exms_gym.objectives import report_unit

    s = _poly_summaries(_maps_with_a_negative_fit())
    ems = s[("munson-slope", "fuel")]["poly"]
    # no exception: the destruction total along the EMS line is NaN, the others are read
    assert math.isnan(ems["exergy_destruction_mj"])
    rate_sum = 1.0 + 2.5 + 4.0  # 1 + P_gen/10 kW at the trajectory's three powers
    assert ems["fuel_kg"] == pytest.approx(rate_sum * report_unit("fuel")[1])
    assert all(math.isfinite(v) for v in s[("munson-slope", "exergy_destruction")]["poly"].values())
    rows = {r["finding"]: r for r in _rows(findings(s, {}))}
    lost = rows["exms1_vs_ems_destruction_poly"]
    assert lost["value"] is None and not evaluable(lost) and lost["verdict"] is False
    assert "not evaluable" in lost["detail"] and "EMS" in lost["detail"]
    assert NOT_EVALUABLE in lost["detail"]
    # the other polynomial finding is read as usual (equal fuel along both lines: 0 %)
    assert rows["exms1_vs_ems_fuel_poly"]["value"] == pytest.approx(0.0)
    assert evaluable(rows["exms1_vs_ems_fuel_poly"])
    assert all(evaluable(r) for f, r in rows.items() if f != "exms1_vs_ems_destruction_poly")
    # the table shows it neither met nor not met
    table = findings_table(list(rows.values())).set_index("finding")
    assert table.loc["exms1_vs_ems_destruction_poly", "m_atv"] == NOT_EVALUABLE_TEXT
    assert table.loc["exms1_vs_ems_fuel_poly", "m_atv"].endswith("✓")


def test_the_report_shows_a_total_the_fit_cannot_give_as_a_dash_with_why(tmp_path, html_tables):
    from agents.evaluate import RESULT_COLUMNS
    from agents.reports.paper import ProfileResults, write_index
    from agents.reports.totals import NOT_EVALUABLE

    s = _poly_summaries(_maps_with_a_negative_fit())
    for summ in s.values():
        summ.update(objective="fuel", costs="poly", soc_final=0.6, grid={}, solve_time_s=1.0)
    for (_, obj), summ in s.items():
        summ["objective"] = obj
    found = _rows(findings(s, {}))
    pr = ProfileResults(name="m_atv", folder=tmp_path, vehicle=pd.DataFrame(), mission_stats={},
                        fits={}, summaries=s)  # fmt: skip
    page = write_index(tmp_path, grid="quick", horizon_s=None, profiles=[pr], found=found,
                       evaluation=pd.DataFrame(columns=list(RESULT_COLUMNS)),
                       machine={"cpu": "cpu", "cores": 2}, wall_s=1.0)  # fmt: skip
    text = page.read_text(encoding="utf-8")
    tables = html_tables(text)
    poly = next(t for t in tables if t and list(t[0]) == ["mission", "strategy", "fuel [kg]",
                                                          "|X_dest,genset| [MJ]",
                                                          "|X_heat,genset| [MJ]"])  # fmt: skip
    ems = next(r for r in poly if r["strategy"] == "EMS")
    assert ems["|X_dest,genset| [MJ]"] == "—" and ems["fuel [kg]"] != "—"
    assert f"—: not evaluable, {NOT_EVALUABLE}" in html.unescape(text)
    # the finding: neither ✓ nor ✗, its note saying why; the summary counts it apart
    summary = next(t for t in tables if t and "finding" in t[0] and "paper" in t[0])
    cell = next(r["m_atv"] for r in summary if "destroys less" in r["finding"]
                and r["mission"] == "munson-slope" and r["m_atv"].startswith("not evaluable"))  # fmt: skip
    assert "✓" not in cell and "✗" not in cell and "not a number" in cell
    met = sum(r["verdict"] for r in found)
    assert f"({met} of {len(found)} met; 1 not evaluable, why in its note)" in html.unescape(text)
