import json
import re

import numpy as np
import pandas as pd
import pytest


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    from agents.reproduce import reproduce

    out = tmp_path_factory.mktemp("repro")
    page = reproduce(
        out, grid="quick", horizon_s=60, progress=False, log=lambda s: None, profiles=("m_atv",)
    )
    return out, page.read_text()


def test_every_figure_of_the_report_exists(report):
    out, text = report
    sources = re.findall(r'<img src="([^"]+)"', text)
    assert len(sources) >= 20
    for number in range(13, 25):  # the counterparts of the paper's Figs. 13-24
        assert any(f"/fig{number}_" in src or src.startswith(f"fig{number}_") for src in sources), (
            number
        )
    for src in sources:
        assert (out / src).is_file(), src
        assert (out / src).stat().st_size > 5000, src
    # each captioned by what it shows, not by the words of its file name
    import html

    for src, caption in re.findall(r'<img src="([^"]+)" alt="[^"]*"><figcaption>(.*?)<', text):
        head, _, rest = src.rsplit("/", 1)[-1].removesuffix(".png").partition("_")
        if head.startswith("fig"):
            shown = html.unescape(caption).partition(" — ")[2]
            assert shown and not shown.startswith(rest.replace("_", " ")), (src, caption)


def test_every_table_is_complete(report):
    _, text = report
    tables = re.findall(r"<table.*?</table>", text, flags=re.S)
    assert len(tables) >= 6
    for table in tables:
        rows = re.findall(r"<tr.*?</tr>", table, flags=re.S)[1:]  # below the header
        assert rows, table[:200]
        width = None
        for row in rows:
            cells = [c.strip() for c in re.findall(r"<td.*?>(.*?)</td>", row, flags=re.S)]
            assert cells and all(c and c.lower() not in ("nan", "none") for c in cells), row
            width = width or len(cells)
            assert len(cells) == width
    for heading in ("vehicle", "missions", "Dynamic Programming", "findings", "Table 3"):
        assert heading in text
    # the grid in the page's lead as a reader takes it in, not as a JSON record
    lead = re.search(r"<p class='lead'>(.*?)</p>", text, flags=re.S).group(1)
    assert "(ΔSOC 0.001, ΔT_gen 2 °C, ΔP_batt 1 kW: 401 × " in lead and "{" not in lead, lead


def test_rerun_skips_what_is_up_to_date(report):
    from agents.reproduce import reproduce

    out, _ = report
    said = []
    reproduce(out, grid="quick", horizon_s=60, progress=False, log=said.append, profiles=("m_atv",))
    assert any("maps: up to date" in s for s in said)
    assert sum("up to date" in s for s in said) >= 10


def _close(cell: str, value: float, digits: int | None = None) -> bool:
    """A number shown rounded (thousands with commas, a unit after it) against its value:
    within half its last shown digit; ``digits``: the decimals it must show."""
    number = cell.split()[0].replace(",", "")
    decimals = len(number.split(".")[1]) if "." in number else 0
    if digits is not None and decimals != digits:
        return False
    return abs(float(number) - value) <= 0.5 * 10.0**-decimals + 1e-12


def _table_with(tables, *columns):
    (table,) = [t for t in tables if t and all(c in t[0] for c in columns)]
    return table


def _summaries_on_disk(out):
    import json

    found = {}
    for f in sorted((out / "dp").glob("*/*/summary.json")):
        found[(f.parent.parent.name, f.parent.name)] = json.loads(f.read_text())
    return found


def test_the_dp_table_holds_the_numbers_of_every_summary(report, html_tables):
    out, text = report
    on_disk = _summaries_on_disk(out)
    rows = _table_with(html_tables(text), "fuel [kg]", "costs")
    assert len(rows) == len(on_disk) >= 9
    columns = {"fuel [kg]": "fuel_kg", "|X_dest,genset| [MJ]": "exergy_destruction_mj",
               "|X_heat,genset| [MJ]": "heat_exergy_mj", "SOC final": "soc_final",
               "T_gen max [°C]": "t_gen_max_c"}  # fmt: skip
    for row in rows:
        key = row["objective"] if row["costs"] == "poly" else f"{row['objective']}_table"
        summ = on_disk[(row["mission"], key)]
        for col, name in columns.items():
            assert _close(row[col], summ[name]), (row["mission"], key, col, row[col], summ[name])
        assert _close(row["SOC final"], summ["soc_final"], 3)
        assert _close(row["T_gen max [°C]"], summ["t_gen_max_c"], 1)


def test_table3_holds_the_solve_times_of_the_summaries(report, html_tables):
    out, text = report
    on_disk = _summaries_on_disk(out)
    from agents.reports.html import quantity

    rows = _table_with(html_tables(text), "EMS ours [s]")
    assert [r["mission"] for r in rows] == ["munson", "munson-slope", "munson-slope-aux40"]
    for row in rows:
        for obj, name in (
            ("fuel", "EMS"),
            ("exergy_destruction", "ExMS 1"),
            ("heat_exergy", "ExMS 2"),
        ):
            summ = on_disk.get((row["mission"], obj))
            want = quantity(summ["solve_time_s"], "s") if summ else "infeasible"
            assert row[f"{name} ours [s]"] == want, (row["mission"], obj)
        assert not any("paper" in col for col in row)  # a cut mission is not the paper's


def test_the_evaluation_tables_follow_their_data(report, html_tables):
    import pandas as pd

    out, text = report
    tables = html_tables(text)
    results = pd.read_csv(out / "evaluate" / "results.csv")
    rows = _table_with(tables, "gap to DP [%]")
    assert len(rows) == len(results)
    # the leaderboard beside the results: every run but the DP's, each with its own gap
    board = pd.read_csv(out / "evaluate" / "leaderboard.csv")
    assert len(board) == int((results.policy != "dp").sum())
    key = ["mission", "objective", "policy"]
    both = board.merge(results, on=key, suffixes=("", "_run"))
    assert len(both) == len(board)
    assert ((both.gap_to_dp_pct - both.gap_to_dp_pct_run).abs().fillna(0.0) < 1e-12).all()
    for row, (_, res) in zip(rows, results.iterrows(), strict=True):
        assert (row["mission"], row["objective"], row["policy"]) == (
            res.mission, res.objective, res.policy)  # fmt: skip
        assert _close(row["SOC-corrected objective"], res.objective_value_soc_corrected)
        assert _close(row["SOC final"], res.soc_final, 3) and _close(row["fuel [kg]"], res.fuel_kg)
        assert row["infeasible steps"] == str(res.infeasible_steps)
        if pd.isna(res.gap_to_dp_pct):
            assert row["gap to DP [%]"] == "no DP"
        else:
            assert _close(row["gap to DP [%]"], res.gap_to_dp_pct, 2)
    # one gap matrix per objective: a row per policy but the DP, a column per mission
    for obj in dict.fromkeys(results.objective):
        sub = results[(results.objective == obj) & (results.policy != "dp")]
        missions = list(dict.fromkeys(sub.mission))
        (matrix,) = [t for t in tables if t and list(t[0]) == ["policy", *missions]
                     and [r["policy"] for r in t] == list(dict.fromkeys(sub.policy))
                     and all(_matrix_cell_is(r, sub, missions) for r in t)]  # fmt: skip
        assert matrix


def _matrix_cell_is(row, sub, missions) -> bool:
    import pandas as pd

    for m in missions:
        hit = sub[(sub.policy == row["policy"]) & (sub.mission == m)]
        if hit.empty:
            ok = row[m] == "—"
        elif pd.isna(hit.gap_to_dp_pct.iloc[0]):
            ok = row[m].startswith("no DP")
        else:
            ok = _close(row[m], float(hit.gap_to_dp_pct.iloc[0]), 2)
        if not ok:
            return False
    return True


def _summaries_with_poly(out):
    import pandas as pd

    from agents.reports.totals import poly_totals
    from exms_gym.maps import load_maps

    maps = load_maps()
    summaries = _summaries_on_disk(out)
    trajs = {k: pd.read_csv(out / "dp" / k[0] / k[1] / "trajectory.csv") for k in summaries}
    for (m, key), summ in summaries.items():
        if not key.endswith("_table"):
            summ["poly"] = poly_totals(trajs[(m, key)], maps, key)
    return summaries, trajs, maps


def test_the_polynomial_totals_are_what_the_dp_optimized(report):
    from agents.reports.totals import TOTAL_KEY
    from exms_gym.objectives import report_unit

    out, _ = report
    summaries, _, _ = _summaries_with_poly(out)
    checked = 0
    for (_, key), summ in summaries.items():
        if "poly" in summ:
            own = summ["poly"][TOTAL_KEY[key]] / report_unit(key)[1]
            assert own == pytest.approx(summ["forward_cost"], rel=1e-6), key
            checked += 1
            for name in TOTAL_KEY.values():  # the fits stay within a few % of the tables
                assert summ["poly"][name] == pytest.approx(summ[name], rel=0.15), (key, name)
    assert checked >= 8


def test_findings_json_holds_the_findings_of_the_results_on_disk(report, html_tables):
    from agents.reports.findings import (
        findings,
        findings_rows,
        findings_table,
        holds,
        map_findings,  # fmt: skip
        read_findings,
    )
    from exms_gym.config import load_vehicle_config

    out, text = report
    rows = read_findings(out / "findings.json")  # every verdict is its value's
    assert all(r["verdict"] is holds(r["value"], r["criterion"]) for r in rows)
    summaries, trajs, maps = _summaries_with_poly(out)
    refused = {(m, o, "poly"): "" for m in ("munson", "munson-slope", "munson-slope-aux40")
               for o in ("fuel", "exergy_destruction", "heat_exergy")
               if (m, o) not in summaries}  # fmt: skip
    found = map_findings(maps) + findings(summaries, trajs, refused)
    want = findings_rows(found, profile="m_atv", config_digest=load_vehicle_config().digest(),
                         grid="quick", horizon_s=60)  # fmt: skip
    assert [(r["mission"], r["finding"]) for r in rows] == [
        (r["mission"], r["finding"]) for r in want
    ]
    for got, exp in zip(rows, want, strict=True):
        got, exp = dict(got), dict(exp)
        value, expected = got.pop("value"), exp.pop("value")
        assert got == exp
        assert value == (pytest.approx(expected) if isinstance(expected, float) else expected)
    ids = {r["finding"] for r in rows}
    assert {"exms1_vs_ems_destruction", "exms1_vs_ems_destruction_poly", "heat_line_faster",
            "heat_eng_above_heat_gen", "exms2_vs_ems_heat", "t_gen_below_40"} <= ids  # fmt: skip
    shown = _table_with(html_tables(text), "finding", "mission", "paper", "m_atv")
    table = findings_table(rows)
    assert len(shown) == len(table)
    for cell, (_, r) in zip(shown, table.iterrows(), strict=True):
        assert cell["mission"] == r["mission"] and cell["m_atv"].startswith(r["m_atv"])
        assert cell["finding"].startswith(r["claim"])


def test_a_damaged_stamp_or_output_redoes_its_part_only(report, caplog):
    import json
    import os

    from agents.reproduce import reproduce

    out, _ = report
    fuel = out / "dp" / "munson" / "fuel"
    want = json.loads((fuel / "summary.json").read_text())
    os.truncate(fuel / "stamp.json", 0)  # an empty stamp
    os.truncate(out / "dp" / "munson-slope" / "fuel" / "summary.json", 10)  # a cut output
    said = []
    reproduce(out, grid="quick", horizon_s=60, progress=False, log=said.append, profiles=("m_atv",))
    redone = [s for s in said if s.startswith("dp ") and "up to date" not in s]
    assert [s.split(":")[0] for s in redone] == ["dp munson fuel (poly)",
                                                 "dp munson-slope fuel (poly)"]  # fmt: skip
    warned = [r.getMessage() for r in caplog.records if r.getMessage().startswith("damaged")]
    assert len(warned) == 2 and all("\n" not in w for w in warned)
    assert json.loads((fuel / "summary.json").read_text())["forward_cost"] == want["forward_cost"]


@pytest.mark.parametrize("profiles", [("no-such-vehicle",), (), ("m_atv", "m_atv")])
def test_bad_profiles_are_refused_before_any_part(tmp_path, profiles):
    from agents.inputs import InputError
    from agents.reproduce import reproduce

    with pytest.raises(InputError, match=r"\(profiles\)"):
        reproduce(tmp_path, horizon_s=60, profiles=profiles, progress=False, log=lambda s: None)
    assert not (tmp_path / "maps").exists()


@pytest.mark.parametrize("workers", [0, -2, 1.5, True])
def test_a_bad_number_of_workers_is_refused_before_any_part(tmp_path, workers):
    from agents.inputs import InputError
    from agents.reproduce import reproduce

    with pytest.raises(InputError, match="whole number >= 1") as err:
        reproduce(tmp_path, horizon_s=60, profiles=("m_atv",), progress=False,
                  log=lambda s: None, workers=workers)  # fmt: skip
    assert err.value.argument == "workers" and not (tmp_path / "maps").exists()


def test_the_command_line_refuses_an_unknown_profile_in_one_line(tmp_path):
    from typer.testing import CliRunner

    from agents.cli import app

    res = CliRunner().invoke(app, ["reproduce", "--out", str(tmp_path / "r"), "--profiles",
                                   "m_atv,nope", "--horizon-s", "10"])  # fmt: skip
    assert res.exit_code == 2
    assert res.output.strip().splitlines()[-1] == (
        "error: unknown vehicle profile 'nope'; expected one of m_atv, m_atv-paper, "
        "m_atv-seiliger or a "
        "vehicle YAML file (--profiles)"
    )
    assert not (tmp_path / "r" / "maps").exists()


def test_a_second_profile_gets_its_own_folder_and_column(report, html_tables):
    """Last in this module: it adds the paper's profile to the shared report."""
    from agents.reports.findings import read_findings
    from agents.reproduce import reproduce
    from exms_gym.profiles import load_vehicle

    out, _ = report
    said = []
    page = reproduce(out, grid="quick", horizon_s=60, progress=False, log=said.append,
                     profiles=("m_atv", "m_atv-paper"))  # fmt: skip
    second = out / "profiles" / "m_atv-paper"
    summary = json.loads((second / "dp" / "munson" / "fuel" / "summary.json").read_text())
    assert summary["vehicle"] == "m_atv-paper"
    assert summary["vehicle_digest"] == load_vehicle("m_atv-paper").digest
    assert (second / "maps" / "fits.json").is_file()
    no_load = pd.read_csv(second / "maps" / "engine_no_load.csv")  # §6.11, the trace's
    assert set(no_load["map"]) == {"VECTO 175kW 6.8l", "VECTO 325kW 12.7l"}
    ratio = no_load["model_fuel_mep_kpa"] / no_load["published_fuel_mep_kpa"]
    assert np.allclose(no_load["model_over_published"], ratio) and ratio.between(0.3, 1.0).all()
    assert not (second / "pareto").exists() and not (second / "evaluate").exists()
    assert any(s.startswith("[m_atv-paper] dp munson fuel (poly): ") for s in said)
    # the first profile's parts were up to date: only the new profile's ran
    assert all("up to date" in s for s in said if s.startswith(("dp ", "maps", "pareto")))
    rows = read_findings(out / "findings.json")
    ids = {p: [(r["mission"], r["finding"]) for r in rows if r["profile"] == p]
           for p in ("m_atv", "m_atv-paper")}  # fmt: skip
    assert ids["m_atv"] == ids["m_atv-paper"] != []  # the same findings, each profile's values
    values = {p: [r["value"] for r in rows if r["profile"] == p] for p in ids}
    assert values["m_atv"] != values["m_atv-paper"]
    (table,) = [t for t in html_tables(page.read_text()) if t and "m_atv-paper" in t[0]]
    assert list(table[0]) == ["finding", "mission", "paper", "m_atv", "m_atv-paper"]
