"""The leaderboard of an evaluation: policy × mission × objective, ranked within each cell.

One row per run of ``results.csv`` (:func:`agents.evaluate.evaluate`) but the DP's, which
is the reference: its gap to the DP, the DP reference grid's own error band
(±``dp_reference_error_pct``, where it was measured), whether the gap lies within it,
SOC_f, charge sustenance, infeasible steps and the policy's time per step.

Ranking rule (:data:`RANKING_RULE`): within each (mission, objective) cell, the runs that
are charge-sustaining and have no infeasible step rank ahead of the others (a run that
broke a limit of the model or drifted off charge is not a like-for-like comparison with
the DP), then by the gap to the DP, lowest first; a run without a gap (no DP reference)
ranks last. ``best`` marks the first online policy of each cell that is charge-sustaining
with no infeasible step; no row of a cell is marked when no online run qualifies. Whether a
run is online is ``results.csv``'s ``online`` column, which the evaluation takes from each
policy's ``describe()`` (``mpc_dp``, reading the offline DP's cost-to-go, is not, nor
``ecms``, tuned on whole runs of the mission it is judged on). Rows
are sorted by mission, objective (both alphabetically), then rank.
"""

from __future__ import annotations

import math

import pandas as pd

from agents.reports import html

__all__ = ["LEADERBOARD_COLUMNS", "RANKING_RULE", "gap_color", "leaderboard", "leaderboard_html"]

RANKING_RULE = (
    "Within each mission and objective, the runs that are charge-sustaining (|SOC_f − "
    "SOC_0| ≤ 0.02) and have no infeasible step rank first, a run that broke a limit of the "
    "model or drifted off charge not being a like-for-like comparison with the DP; then by "
    "the SOC-corrected gap to the DP, lowest first; a run without a DP reference last. ★ "
    "marks the best online policy of each cell: the first that is charge-sustaining with no "
    "infeasible step (none where no online run is). The reference band is the DP reference "
    "grid's own error against the paper grid, where it was measured: a gap of −band or "
    "more is within the reference's resolution."
)
LEADERBOARD_COLUMNS = (
    "mission", "objective", "rank", "policy", "online", "best", "gap_to_dp_pct",
    "reference_band_pct", "within_band", "soc_final", "charge_sustaining",
    "infeasible_steps", "ms_per_step",
)  # fmt: skip
#: the columns of ``results.csv`` the leaderboard reads
_NEEDED = ("mission", "objective", "policy", "online", "gap_to_dp_pct", "dp_reference_error_pct",
           "soc_final", "charge_sustaining", "infeasible_steps", "ms_per_step")  # fmt: skip


def leaderboard(results: pd.DataFrame) -> pd.DataFrame:
    """The ranked runs of ``results`` (``results.csv``), :data:`LEADERBOARD_COLUMNS`.

    Args:
        results: one row per run, the DP's among them or not.

    Raises:
        ValueError: ``results`` lacks a column the leaderboard reads.
    """
    missing = [c for c in _NEEDED if c not in results.columns]
    if missing:
        raise ValueError(f"the results have no column {', '.join(missing)}")
    d = results[results["policy"] != "dp"]
    gap = d["gap_to_dp_pct"].astype(float)
    band = d["dp_reference_error_pct"].astype(float)
    clean = d["charge_sustaining"].astype(bool) & (d["infeasible_steps"].astype(int) == 0)
    board = pd.DataFrame({
        "mission": d["mission"].astype(str),
        "objective": d["objective"].astype(str),
        "policy": d["policy"].astype(str),
        "online": d["online"].astype(bool),
        "gap_to_dp_pct": gap,
        "reference_band_pct": band,
        "within_band": pd.array([None if math.isnan(g) or math.isnan(b) else bool(g >= -b)
                                 for g, b in zip(gap, band, strict=True)], dtype="boolean"),
        "soc_final": d["soc_final"].astype(float),
        "charge_sustaining": d["charge_sustaining"].astype(bool),
        "infeasible_steps": d["infeasible_steps"].astype(int),
        "ms_per_step": d["ms_per_step"].astype(float),
        "_unclean": ~clean,
        "_no_gap": gap.isna(),
    })  # fmt: skip
    board = board.sort_values(
        ["mission", "objective", "_unclean", "_no_gap", "gap_to_dp_pct"], kind="stable"
    )
    board["rank"] = board.groupby(["mission", "objective"]).cumcount() + 1
    eligible = board["online"] & ~board["_unclean"]
    seen = eligible.astype(int).groupby([board["mission"], board["objective"]]).cumsum()
    board["best"] = eligible & (seen == 1)
    return board[list(LEADERBOARD_COLUMNS)].reset_index(drop=True)


def _flag(v: object) -> str:
    return "—" if v is None or v is pd.NA else "yes" if v else "no"


def gap_color(gap: float) -> str:
    """The background of a gap (in %): green at 0, through yellow to red at 100 % and
    beyond (on a log scale), blue below 0 (a policy beat the DP on its grid), grey where
    there is none."""
    if gap is None or math.isnan(gap):
        return "#e6e6e6"
    if gap < 0:
        return "hsl(210,60%,85%)"
    frac = min(1.0, math.log10(1.0 + gap) / 2.0)
    return f"hsl({120 * (1 - frac):.0f},65%,78%)"


def leaderboard_html(board: pd.DataFrame) -> str:
    """:func:`leaderboard` as an HTML table: the best row's policy as ``★ name`` on green,
    each gap on the background ``gap_color`` gives it (the gap matrices' scale,
    :func:`gap_color`), a missing band or gap as "—" / "no DP"."""
    columns = ["rank", "mission", "objective", "policy", "online", "gap to the DP [%]",
               "reference band [%]", "within band", "SOC final", "charge-sustaining",
               "infeasible steps", "ms/step"]  # fmt: skip
    rows, classes, last = [], [], None
    for r in board.itertuples(index=False):
        gap, band = float(r.gap_to_dp_pct), float(r.reference_band_pct)
        rows.append([
            html.Cell(str(r.rank), cls="num"), r.mission, r.objective,
            html.Cell(f"★ {r.policy}", cls="ok") if r.best else html.Cell(r.policy),
            "yes" if r.online else "no (offline)",
            html.Cell("no DP" if math.isnan(gap) else html.quantity(gap, "%", signed=True),
                      cls="num", background=gap_color(gap)),
            html.Cell("—" if math.isnan(band) else "±" + html.quantity(band, "%"), cls="num"),
            _flag(r.within_band), html.Cell(html.quantity(r.soc_final, ""), cls="num"),
            _flag(r.charge_sustaining), html.Cell(str(r.infeasible_steps), cls="num"),
            html.Cell(html.quantity(r.ms_per_step, "ms"), cls="num"),
        ])  # fmt: skip
        classes.append("group" if (r.mission, r.objective) != last and last is not None else "")
        last = (r.mission, r.objective)
    return html.cell_table(columns, rows, classes)
