"""The DP's grid convergence on the report page: the table ``exms dp convergence
--publish`` keeps (``agents/data/convergence.csv``), quick → reference → paper grid per
mission and objective, with its solve times and what it was measured on.

The paper grid takes minutes per solve, so the table is measured once and kept, not run
by ``exms reproduce``; a table measured on another vehicle configuration or model version
than the report's is shown as such, with the command that measures it again.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from agents import reference_errors
from agents.reports import html
from agents.reports.kept_study import other_model

__all__ = ["REFRESH_COMMAND", "convergence_section", "convergence_table"]

REFRESH_COMMAND = "exms dp convergence --out runs/convergence --publish"


def convergence_table(table: pd.DataFrame) -> pd.DataFrame:
    """One row per (mission, objective): each grid's SOC-corrected total, its error
    against the finest grid and its solve time, the grids in the table's order."""
    grids = list(dict.fromkeys(table.grid))
    rows = []
    for (mission, objective), cell in table.groupby(["mission", "objective"], sort=False):
        row: dict[str, object] = {"mission": mission, "objective": objective,
                                  "unit": cell.unit.iloc[0]}  # fmt: skip
        by_grid = cell.set_index("grid")
        for g in grids:
            solved = g in by_grid.index and by_grid.status[g] == "solved"
            row[f"{g} total"] = float(by_grid.value[g]) if solved else float("nan")
            row[f"{g} error [%]"] = float(by_grid.error_pct[g]) if solved else float("nan")
            row[f"{g} solve [s]"] = float(by_grid.solve_time_s[g]) if g in by_grid.index else (
                float("nan"))  # fmt: skip
        rows.append(row)
    return pd.DataFrame(rows)


def convergence_section(config_digest: str, model_version: str, *,
                        table_file: Path | None = None,
                        errors_file: Path | None = None) -> list[str]:  # fmt: skip
    """The kept table as HTML parts, said to be current only when it was measured on
    ``config_digest`` and ``model_version`` (the report's vehicle and model)."""
    table_file = reference_errors.CONVERGENCE_TABLE if table_file is None else table_file
    on = reference_errors.measured_on(errors_file)
    head = ["<h3>Grid convergence of the DP reference</h3>"]
    refresh = f"<code>{html.escape(REFRESH_COMMAND)}</code>"
    if on is None or not table_file.is_file():
        return head + [f"<p>No convergence table is kept; {refresh} measures one.</p>"]
    table = pd.read_csv(table_file)
    other = other_model(on, config_digest, model_version)
    if not other:
        note = (f"<p>Measured on this vehicle configuration ({html.escape(config_digest)}) "
                f"and model version ({html.escape(model_version)}). The reference grid's "
                "error is the band printed beside every gap of <code>exms evaluate</code>; "
                f"{refresh} measures it again.</p>")  # fmt: skip
    else:
        note = (f"<p><b>Measured on another model</b>: on {html.escape('; '.join(other))}. "
                "The numbers below are not this model's, and <code>exms evaluate</code> "
                f"prints no band. {refresh} measures them again.</p>")  # fmt: skip
    shown = convergence_table(table)
    # errors near the 0.05 % target: three decimals, as the unitless columns get
    units = {c: "" for c in shown.columns if c.endswith("error [%]")}
    return head + [note, html.table(shown, units)]
