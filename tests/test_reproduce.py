import re

import pytest


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    from agents.reproduce import reproduce

    out = tmp_path_factory.mktemp("repro")
    page = reproduce(out, grid="quick", horizon_s=60, progress=False, log=lambda s: None)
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


def test_rerun_skips_what_is_up_to_date(report):
    from agents.reproduce import reproduce

    out, _ = report
    said = []
    reproduce(out, grid="quick", horizon_s=60, progress=False, log=said.append)
    assert any("maps: up to date" in s for s in said)
    assert sum("up to date" in s for s in said) >= 10


def _close(cell: str, value: float) -> bool:
    """A number shown to four significant digits (thousands with commas) against its value."""
    shown = float(cell.replace(",", ""))
    return abs(shown - value) <= max(5e-4 * abs(value), 0.5 if abs(value) >= 1e4 else 0.0)


def _table_with(tables, column):
    (table,) = [t for t in tables if t and column in t[0]]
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
    rows = _table_with(html_tables(text), "fuel [kg]")
    assert len(rows) == len(on_disk) >= 9
    columns = {"fuel [kg]": "fuel_kg", "|X_dest,genset| [MJ]": "exergy_destruction_mj",
               "|X_heat,genset| [MJ]": "heat_exergy_mj", "SOC final": "soc_final",
               "T_gen max [°C]": "t_gen_max_c"}  # fmt: skip
    for row in rows:
        key = row["objective"] if row["costs"] == "poly" else f"{row['objective']}_table"
        summ = on_disk[(row["mission"], key)]
        for col, name in columns.items():
            assert _close(row[col], summ[name]), (row["mission"], key, col, row[col], summ[name])


def test_table3_holds_the_solve_times_of_the_summaries(report, html_tables):
    out, text = report
    on_disk = _summaries_on_disk(out)
    rows = _table_with(html_tables(text), "fuel ours [s]")
    assert [r["mission"] for r in rows] == ["munson", "munson-slope", "munson-slope-aux40"]
    for row in rows:
        for obj in ("fuel", "exergy_destruction", "heat_exergy"):
            summ = on_disk.get((row["mission"], obj))
            want = f"{summ['solve_time_s']:.1f}" if summ else "infeasible"
            assert row[f"{obj} ours [s]"] == want, (row["mission"], obj)
        assert not any("paper" in col for col in row)  # a cut mission is not the paper's


def test_the_evaluation_and_findings_tables_follow_their_data(report, html_tables):
    import pandas as pd

    from agents.reports.findings import findings

    out, text = report
    tables = html_tables(text)
    results = pd.read_csv(out / "evaluate" / "results.csv")
    rows = _table_with(tables, "gap_to_dp_pct")
    assert len(rows) == len(results)
    for row, (_, res) in zip(rows, results.iterrows(), strict=True):
        assert (row["mission"], row["objective"], row["policy"]) == (
            res.mission, res.objective, res.policy)  # fmt: skip
        for col in ("objective_value_soc_corrected", "soc_final", "fuel_kg"):
            assert _close(row[col], res[col]), (row["policy"], col)
        if pd.isna(res.gap_to_dp_pct):
            assert row["gap_to_dp_pct"] == "no DP"
        else:
            assert _close(row["gap_to_dp_pct"], res.gap_to_dp_pct)
    summaries = _summaries_on_disk(out)
    trajs = {k: pd.read_csv(out / "dp" / k[0] / k[1] / "trajectory.csv") for k in summaries}
    expected = [f.as_row() for f in findings(summaries, trajs)]
    assert _table_with(tables, "direction agrees") == [
        {k: str(v) for k, v in r.items()} for r in expected
    ]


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
    reproduce(out, grid="quick", horizon_s=60, progress=False, log=said.append)
    redone = [s for s in said if s.startswith("dp ") and "up to date" not in s]
    assert [s.split(":")[0] for s in redone] == ["dp munson fuel (poly)",
                                                 "dp munson-slope fuel (poly)"]  # fmt: skip
    warned = [r.getMessage() for r in caplog.records if r.getMessage().startswith("damaged")]
    assert len(warned) == 2 and all("\n" not in w for w in warned)
    assert json.loads((fuel / "summary.json").read_text())["forward_cost"] == want["forward_cost"]
