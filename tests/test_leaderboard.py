"""The leaderboard: runs ranked within each mission and objective, the best online one
marked, in leaderboard.csv and at the top of the evaluation's report."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from agents.reports.leaderboard import (
    LEADERBOARD_COLUMNS,
    gap_color,
    leaderboard,
    leaderboard_html,
)

MPC_DP = "mpc_dp (offline DP terminal)"


OFFLINE = {"dp", MPC_DP, "mine.py:oracle"}


def _run(mission, policy, gap, *, band=math.nan, sustaining=True, infeasible=0, soc=0.6):
    return {"mission": mission, "objective": "fuel", "policy": policy,
            "online": policy not in OFFLINE, "gap_to_dp_pct": gap,
            "dp_reference_error_pct": band, "soc_final": soc, "charge_sustaining": sustaining,
            "infeasible_steps": infeasible, "ms_per_step": 0.1 + len(policy) / 100,
            "fuel_kg": 1.0}  # fmt: skip


def _results() -> pd.DataFrame:
    """Two cells, mission "b" (no band, no online run that qualifies) given before "a"."""
    return pd.DataFrame([
        _run("b", "dp", 0.0),
        _run("b", "rule", 1.0, infeasible=2),
        _run("b", "aecms", 0.2, sustaining=False, soc=0.55),
        _run("b", MPC_DP, 0.1),
        _run("a", "dp", 0.0, band=0.3),
        _run("a", "mpc", 2.0, band=0.3),
        _run("a", "ppo", math.nan, band=0.3),
        _run("a", "rule", -2.0, band=0.3, infeasible=3),
        _run("a", "aecms", 0.5, band=0.3, sustaining=False, soc=0.64),
        _run("a", "ecms", 1.0, band=0.3),
        _run("a", MPC_DP, -0.5, band=0.3),
        _run("a", "mine.py:oracle", -0.2, band=0.3),
    ])  # fmt: skip


def test_runs_rank_clean_ones_first_then_by_gap_and_the_best_online_one_is_marked():
    board = leaderboard(_results())
    assert tuple(board.columns) == LEADERBOARD_COLUMNS
    assert "dp" not in set(board.policy)
    assert list(zip(board.mission, board["rank"], strict=True)) == [
        ("a", 1), ("a", 2), ("a", 3), ("a", 4), ("a", 5), ("a", 6), ("a", 7),
        ("b", 1), ("b", 2), ("b", 3)]  # fmt: skip
    # clean (charge-sustaining, no infeasible step) by gap, the NaN gap last among them;
    # then the infeasible run with the lowest gap and the one off charge
    assert list(board[board.mission == "a"].policy) == [
        MPC_DP, "mine.py:oracle", "ecms", "mpc", "ppo", "rule", "aecms"]  # fmt: skip
    assert list(board[board.mission == "b"].policy) == [MPC_DP, "aecms", "rule"]
    # the best: the first online clean run, not mpc_dp, not the offline user policy, not
    # the infeasible run of the lowest gap; none in "b", where no online run is clean
    assert list(board[board.best].policy) == ["ecms"]
    online = dict(zip(board.policy, board.online, strict=False))
    assert not online[MPC_DP] and not online["mine.py:oracle"]
    assert online["ecms"] and online["rule"] and online["ppo"]
    # the band: the reference's error where measured, and whether the gap is within it
    a = board[board.mission == "a"].set_index("policy")
    assert (a.reference_band_pct == 0.3).all()
    assert bool(a.within_band["ecms"]) and not bool(a.within_band[MPC_DP])
    assert not bool(a.within_band["rule"]) and bool(a.within_band["mine.py:oracle"])
    assert pd.isna(a.within_band["ppo"])
    b = board[board.mission == "b"]
    assert b.reference_band_pct.isna().all() and b.within_band.isna().all()
    # every other column is the run's own
    res = _results().set_index(["mission", "policy"])
    for r in board.itertuples(index=False):
        src = res.loc[(r.mission, r.policy)]
        assert (r.soc_final, r.infeasible_steps, r.charge_sustaining, r.ms_per_step) == (
            src.soc_final, src.infeasible_steps, src.charge_sustaining, src.ms_per_step)  # fmt: skip


def test_online_is_the_results_column_and_nothing_else():
    """A run's name does not decide: the column does, for mpc_dp as for any other."""
    res = _results()
    res["online"] = res.policy != "ecms"
    board = leaderboard(res)
    assert list(board[board.best].policy) == [MPC_DP, MPC_DP]  # in "a" and in "b"
    assert not board.set_index(["mission", "policy"]).online[("a", "ecms")]


def test_results_without_a_needed_column_are_refused():
    with pytest.raises(ValueError, match="charge_sustaining"):
        leaderboard(_results().drop(columns=["charge_sustaining"]))
    with pytest.raises(ValueError, match="online"):
        leaderboard(_results().drop(columns=["online"]))


def test_the_html_marks_the_best_row_and_colours_each_gap(html_tables):
    board = leaderboard(_results())
    text = leaderboard_html(board)
    (rows,) = html_tables(text)
    assert [r["policy"].lstrip("★ ") for r in rows] == list(board.policy)
    assert [r["policy"] for r in rows if r["policy"].startswith("★")] == ["★ ecms"]
    assert [r["rank"] for r in rows] == [str(k) for k in board["rank"]]
    by = {(r["mission"], r["policy"].lstrip("★ ")): r for r in rows}
    assert by[("a", "ecms")]["gap to the DP [%]"] == "+1.00"
    assert by[("a", "ppo")]["gap to the DP [%]"] == "no DP"
    assert by[("a", "ecms")]["reference band [%]"] == "±0.30"
    assert by[("b", "rule")]["reference band [%]"] == "—"
    assert by[("b", "rule")]["within band"] == "—" and by[("a", "rule")]["within band"] == "no"
    assert by[("a", MPC_DP)]["online"] == "no (offline)" and by[("a", "rule")]["online"] == "yes"
    assert by[("b", "aecms")]["charge-sustaining"] == "no"
    # each gap cell's background is the gap matrices' colour of its gap
    for gap in (1.0, -2.0, 2.0):
        assert f'style="background:{gap_color(gap)}"' in text
    assert f'style="background:{gap_color(math.nan)}"' in text


ORACLE = """
import numpy as np
from agents.policies.interface import Policy


class Oracle(Policy):
    name = "oracle"

    def __init__(self, pt):
        self.pt = pt

    def act(self, inp):
        return np.array([1.0 if inp.soc < 0.6 else -1.0], dtype=np.float32)

    def describe(self):
        return {**super().describe(), "online": False}
"""


@pytest.fixture(scope="module")
def evaluated(tmp_path_factory):
    """``exms evaluate`` of the DP, two online policies and an offline user policy on a
    two-minute mission, the DP on a coarse grid."""
    from typer.testing import CliRunner

    from agents.cli import app

    folder = tmp_path_factory.mktemp("board")
    t = np.arange(121.0)
    v = 10.0 * np.clip(np.minimum(t / 15.0, (120.0 - t) / 15.0), 0.0, 1.0)
    pd.DataFrame({"time_s": t, "speed_mps": v, "grade": 0.03 * np.sin(t / 20.0)}).to_csv(
        folder / "short.csv", index=False
    )
    (folder / "grid.yaml").write_text("d_soc: 0.002\nd_temp_c: 5.0\nd_p_batt_w: 2000.0\n")
    (folder / "mine.py").write_text(ORACLE)
    out = folder / "out"
    policies = f"dp,power_follower,aecms,ecms,{folder / 'mine.py'}:Oracle"
    done = CliRunner().invoke(app, ["evaluate", "--policies", policies, "--missions",
                                    str(folder / "short.csv"), "--objectives", "fuel",
                                    "--grid", str(folder / "grid.yaml"), "--out", str(out)])  # fmt: skip
    assert done.exit_code == 0, done.output
    return out


def test_evaluate_writes_the_leaderboard_of_its_results(evaluated, html_tables):
    results = pd.read_csv(evaluated / "results.csv")
    board = pd.read_csv(evaluated / "leaderboard.csv")
    assert tuple(board.columns) == LEADERBOARD_COLUMNS
    runs = results[results.policy != "dp"].set_index("policy")
    assert sorted(board.policy) == sorted(runs.index) and len(runs) == 4
    assert list(board["rank"]) == [1, 2, 3, 4]
    for r in board.itertuples(index=False):
        src = runs.loc[r.policy]
        assert (r.mission, r.objective) == (src.mission, src.objective)
        assert r.gap_to_dp_pct == pytest.approx(src.gap_to_dp_pct, rel=1e-12)
        assert (r.soc_final, r.infeasible_steps, bool(r.charge_sustaining)) == (
            src.soc_final, src.infeasible_steps, bool(src.charge_sustaining))  # fmt: skip
        assert r.ms_per_step == pytest.approx(src.ms_per_step, rel=1e-12)
    assert not np.isnan(board.gap_to_dp_pct).any()
    # the user policy whose describe() says it is not online, and ECMS, whose factor is
    # tuned on the whole mission it runs on, are no online results, and not marked
    assert "offline" not in json.loads((evaluated / "notes.json").read_text())
    assert dict(zip(results.policy, results.online, strict=True))["dp"] == False  # noqa: E712
    online = dict(zip(board.policy, board.online, strict=True))
    assert online == {"oracle": False, "power_follower": True, "aecms": True, "ecms": False}
    assert not board[board.policy.isin(["oracle", "ecms"])].best.any()
    # the rule, recomputed from results.csv: clean runs first, then by gap
    clean = runs.charge_sustaining.astype(bool) & (runs.infeasible_steps == 0)
    want = sorted(runs.index, key=lambda p: (not clean[p], runs.gap_to_dp_pct[p]))
    assert list(board.policy) == want
    best = [p for p in want if clean[p] and online[p]][:1]
    assert list(board[board.best].policy) == best
    # report.html: the leaderboard is the first table, its rows those of leaderboard.csv
    text = (evaluated / "report.html").read_text()
    first = html_tables(text)[0]
    assert [r["policy"].lstrip("★ ") for r in first] == list(board.policy)
    assert [r["policy"].startswith("★") for r in first] == list(board.best)
    assert text.index("Leaderboard") < text.index("<h2>Results</h2>")
