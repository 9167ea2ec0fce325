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
         "objective_value_soc_corrected": [2.0, 2.1, 2.3], "gap_to_dp_pct": [0.0, 5.0, 15.0],
         "infeasible_steps": [0, 0, 2], "soc_final": [0.6, 0.59, 0.62],
         "fuel_kg": [2.0, 2.1, 2.3], "wall_time_s": [1.0, 0.5, 0.1]}
    )  # fmt: skip


def test_evaluation_report_shows_its_results_and_notes(tmp_path, html_tables):
    from agents.reports.evaluation import write_report

    df = _results()
    notes = {"grid": "quick", "failed": {"m/fuel/x": "no <model>"}, "tuned": {"m/fuel/ecms": 2}}
    page = write_report(tmp_path, df, {}, notes)
    text = page.read_text()
    (rows,) = html_tables(text)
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
    assert list(shown["gap_to_dp_pct"]) == [0.0, "no DP", 15.0]
    summaries = {("munson", "fuel"): {"solve_time_s": 12.34},
                 ("munson", "heat_exergy"): {"solve_time_s": 7.06}}  # fmt: skip
    (row,) = table3(["munson"], summaries, with_paper=True).to_dict("records")
    assert row["fuel ours [s]"] == "12.3" and row["heat_exergy ours [s]"] == "7.1"
    assert row["exergy_destruction ours [s]"] == "infeasible"
    assert row["fuel paper [min]"] == PAPER_TABLE3_MIN["munson"][0]
    (row,) = table3(["munson"], summaries, with_paper=False).to_dict("records")
    assert not any("paper" in key for key in row)


def test_reports_import_no_evaluator_runner_or_cli():
    code = (
        "import sys, agents.reports.evaluation, agents.reports.paper, agents.reports.dp, "
        "agents.reports.maps, agents.reports.missions\n"
        "bad = [m for m in sys.modules if m in ('agents.evaluate', 'agents.reproduce', "
        "'agents.dp_runs') or m.startswith('agents.cli') or m == 'matplotlib.pyplot']\n"
        "assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
