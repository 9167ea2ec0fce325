"""The report writers: the HTML writer, the plotting helper, the evaluation and paper
tables, and the import direction (reports take data, they import no evaluator or CLI)."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from agents.reports import html
from agents.reports.plotting import pyplot, save


def test_text_from_data_is_escaped_everywhere():
    df = pd.DataFrame({"policy": ["<b>x</b> & y"], "value": [1.5]})
    text = html.page("a <title>", [html.table(df), html.image("f&g.png", "cap <i>"),
                                   html.bullets({"k<": "v>"})])  # fmt: skip
    assert "<b>x</b>" not in text and "&lt;b&gt;x&lt;/b&gt; &amp; y" in text
    assert "<title>a &lt;title&gt;</title>" in text
    assert 'src="f&amp;g.png"' in text and "<figcaption>cap &lt;i&gt;</figcaption>" in text
    assert "<li>k&lt;: v&gt;</li>" in text


@pytest.mark.parametrize(
    ("value", "shown"),
    [(0.0, "0"), (1.23456, "1.235"), (12345.6, "12,346"), (2.5e8, "2.5e+08"),
     (1e-5, "1e-05"), (-0.61234, "-0.6123")],
)  # fmt: skip
def test_numbers_keep_four_significant_digits(value, shown):
    assert html.number(value) == shown


@pytest.mark.parametrize(
    ("value", "unit", "shown"),
    [(2.1721779, "kg", "2.172"), (39.514185, "MJ", "39.51"), (-0.009179, "%", "-0.01"),
     (15.7101, "%", "15.71"), (-0.0001, "%", "0.00"), (56.2465, "°C", "56.2"), (0.59901, "", "0.599"),
     (1963.4, "rpm", "1963"), (30.544, "s", "30.5"), (8.47, "s", "8.47"), (12345.6, "kg", "12,346"),
     (None, "kg", "—"), (float("nan"), "%", "—"), ("solved", "", "solved"), (2.5e8, "W", "2.5e+08")],
)  # fmt: skip
def test_quantities_keep_the_precision_of_their_unit(value, unit, shown):
    assert html.quantity(value, unit) == shown


def test_quantities_signed_and_with_their_unit():
    assert html.quantity(0.1035, "%", signed=True, with_unit=True) == "+0.10 %"
    assert html.quantity(-17.2, "%", signed=True) == "-17.20"
    assert html.quantity(0.0001, "%", signed=True) == "0.00"  # no sign on a shown zero
    assert html.quantity(82.68, "°C", with_unit=True) == "82.7 °C"


def test_a_column_is_shown_in_the_unit_of_its_header(html_tables):
    df = pd.DataFrame({"fuel [kg]": [2.17217, 10.0], "gap [%]": [-0.009179, 15.71],
                       "SOC final": [0.59901, 0.6], "n": [1.23456, 2.0]})  # fmt: skip
    assert html.unit_of("fuel [kg]") == "kg" and html.unit_of("SOC final") is None
    (rows,) = html_tables(html.page("t", [html.table(df, {"SOC final": ""})]))
    assert rows[0] == {"fuel [kg]": "2.172", "gap [%]": "-0.01", "SOC final": "0.599", "n": "1.235"}
    assert rows[1] == {"fuel [kg]": "10.00", "gap [%]": "15.71", "SOC final": "0.600", "n": "2"}


def test_cell_tables_escape_and_style_their_cells(html_tables):
    text = html.cell_table(
        ["a", "b"], [[html.Cell("x<y", note="n&", cls="ok"), "z"], ["p", html.Cell("q", background="red")]],
        ["group", ""],
    )  # fmt: skip
    assert (
        '<tr class="group"><td class="ok">x&lt;y<br><span class="note">n&amp;</span></td>' in text
    )
    assert '<td style="background:red">q</td>' in text
    assert html_tables(text) == [[{"a": "x<yn&", "b": "z"}, {"a": "p", "b": "q"}]]


def test_tables_read_back_as_the_dataframe(html_tables):
    df = pd.DataFrame({"mission": ["a", "b"], "fuel_kg": [1.23449, 21234.4], "n": [3, 4]})
    (rows,) = html_tables(html.page("t", [html.table(df)]))
    assert rows == [{"mission": "a", "fuel_kg": "1.234", "n": "3"},
                    {"mission": "b", "fuel_kg": "21,234", "n": "4"}]  # fmt: skip


def test_save_titles_writes_and_closes(tmp_path):
    plt = pyplot()
    fig, ax = plt.subplots()
    ax.plot([0, 1], [1, 0])
    path = save(fig, tmp_path / "sub" / "f.png", "the title")
    assert path.is_file() and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert fig.get_suptitle() == "the title"
    assert not plt.fignum_exists(fig.number)
    assert pyplot() is plt and plt.get_backend().lower() == "agg"


def _results():
    return pd.DataFrame(
        {"mission": ["m"] * 3, "objective": ["fuel"] * 3, "policy": ["dp", "ecms", "rule"],
         "online": [False, True, True], "objective_value_soc_corrected": [2.0, 2.1, 2.3], "gap_to_dp_pct": [0.0, 5.0, 15.0],
         "infeasible_steps": [0, 0, 2], "soc_final": [0.6, 0.59, 0.62],
         "fuel_kg": [2.0, 2.1, 2.3], "wall_time_s": [1.0, 0.5, 0.1],
         "dp_reference_error_pct": [0.1] * 3, "charge_sustaining": [True] * 3,
         "ms_per_step": [0.5, 0.1, 0.01]}
    )  # fmt: skip


def test_evaluation_report_shows_its_results_and_notes(tmp_path, html_tables):
    from agents.reports.evaluation import write_report

    df = _results()
    notes = {"grid": "quick", "failed": {"m/fuel/x": "no <model>"}, "tuned": {"m/fuel/ecms": 2}}
    page = write_report(tmp_path, df, {}, notes)
    text = page.read_text()
    board, rows = html_tables(text)  # the leaderboard first, then every run
    assert [r["policy"] for r in board] == ["★ ecms", "rule"]
    assert [float(r["gap_to_dp_pct"]) for r in rows] == [0.0, 5.0, 15.0]
    assert [r["policy"] for r in rows] == ["dp", "ecms", "rule"]
    assert (tmp_path / "figures" / "gaps.png").is_file() and 'src="figures/gaps.png"' in text
    assert "m/fuel/x: no &lt;model&gt;" in text and "m/fuel/ecms: 2" in text


def test_evaluation_report_without_gaps_draws_no_gap_figure(tmp_path):
    from agents.reports.evaluation import write_report

    df = _results().assign(gap_to_dp_pct=math.nan)
    text = write_report(tmp_path, df, {}, {"grid": "quick"}).read_text()
    assert not (tmp_path / "figures" / "gaps.png").exists() and "gaps.png" not in text


def test_paper_tables_follow_their_inputs():
    from agents.reports.paper import PAPER_TABLE3_MIN, evaluation_table, table3

    shown = evaluation_table(_results().assign(gap_to_dp_pct=[0.0, np.nan, 15.0]))
    assert list(shown["gap to DP [%]"]) == ["0.00", "no DP", "15.00"]
    assert list(shown["SOC-corrected objective"]) == ["2.000 kg", "2.100 kg", "2.300 kg"]
    assert list(shown["infeasible steps"]) == ["0", "0", "2"]
    summaries = {("munson", "fuel"): {"solve_time_s": 12.34},
                 ("munson", "heat_exergy"): {"solve_time_s": 7.06}}  # fmt: skip
    (row,) = table3(["munson"], summaries, with_paper=True).to_dict("records")
    assert row["EMS ours [s]"] == "12.3" and row["ExMS 2 ours [s]"] == "7.06"
    assert row["ExMS 1 ours [s]"] == "infeasible"
    assert row["EMS paper [min]"] == PAPER_TABLE3_MIN["munson"][0]
    (row,) = table3(["munson"], summaries, with_paper=False).to_dict("records")
    assert not any("paper" in key for key in row)


def test_the_gap_matrices_are_policy_by_mission_and_coloured_by_gap():
    from agents.reports.leaderboard import gap_color
    from agents.reports.paper import gap_matrices

    df = pd.concat([_results(), _results().assign(mission="n", gap_to_dp_pct=[0.0, -1.0, np.nan])])
    (obj, (columns, rows)), = gap_matrices(df).items()  # fmt: skip
    assert obj == "fuel" and columns == ["policy", "m", "n"]
    assert [r[0].text for r in rows] == ["ecms", "rule"]  # the DP is the reference, left out
    (ecms_m, ecms_n), (rule_m, rule_n) = (r[1:] for r in rows)
    assert (ecms_m.text, ecms_n.text, rule_m.text, rule_n.text) == (
        "+5.00 %",
        "-1.00 %",
        "+15.00 %",
        "no DP",
    )
    assert rule_m.note == "2 infeasible steps" and ecms_m.note == ""
    assert ecms_m.background == gap_color(5.0) != gap_color(15.0) == rule_m.background
    assert gap_color(-1.0) != gap_color(0.0) and gap_color(np.nan) == rule_n.background
    hues = [float(gap_color(g).split("(")[1].split(",")[0]) for g in (0.0, 5.0, 50.0, 100.0, 500.0)]
    assert hues == sorted(hues, reverse=True) and hues[0] == 120 and hues[-1] == hues[-2] == 0


def test_the_mission_table_gives_each_quantity_its_unit():
    from agents.reports.paper import mission_table

    rows = mission_table({"a": {"duration_s": 1800, "distance_km": 15.7412, "elevation_m": -0.0018,
                                "t_mot_max_c": 45.123, "energy_req_mj": 31.75321,
                                "new_figure_kw": 2.5}})  # fmt: skip
    assert rows.to_dict("records") == [
        {"quantity": "duration [s]", "a": "1800"}, {"quantity": "distance [km]", "a": "15.7"},
        {"quantity": "net elevation [m]", "a": "0.0"},
        {"quantity": "motor temperature, max [°C]", "a": "45.1"},
        {"quantity": "electrical demand P_req: energy [MJ]", "a": "31.75"},
        {"quantity": "new figure [kW]", "a": "2.50"},  # a figure without a label: its key
    ]  # fmt: skip


def test_every_figure_of_a_mission_has_a_label():
    from exms_gym.config import load_vehicle_config
    from exms_gym.demand import STAT_LABELS, summarize
    from exms_gym.missions import load_mission

    figures = {k for k in summarize(load_mission("munson"), load_vehicle_config()) if k
               not in ("name", "infeasible")}  # fmt: skip
    assert figures == set(STAT_LABELS)


def test_reports_import_no_evaluator_runner_or_cli():
    code = (
        "import sys, agents.reports.evaluation, agents.reports.paper, agents.reports.dp, "
        "agents.reports.maps, agents.reports.missions\n"
        "bad = [m for m in sys.modules if m in ('agents.evaluate', 'agents.reproduce', "
        "'agents.dp_runs') or m.startswith('agents.cli') or m == 'matplotlib.pyplot']\n"
        "assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_a_figure_is_captioned_by_what_it_shows():
    from agents.reports.paper import _caption

    assert (
        _caption("fig07_map_fuel") == "Fig. 7 — the genset's efficiency and the EMS operating line"
    )
    assert _caption("fig99_new_plot") == "Fig. 99 — new plot"  # none written: the name's words
