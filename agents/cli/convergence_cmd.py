"""``exms dp convergence``: the DP's totals and solve times from the quick to the paper grid."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer


def _items(text: str) -> list[str]:
    return [t.strip() for t in text.split(",") if t.strip()]


def convergence(
    out: Annotated[Path, typer.Option("--out", help="Output folder (a rerun resumes).")],
    missions: Annotated[
        str, typer.Option("--missions", help="Comma-separated missions.")
    ] = "munson,munson-slope,munson-slope-aux40",
    objectives: Annotated[
        str, typer.Option("--objectives", help="Comma-separated objectives.")
    ] = "fuel,exergy_destruction,heat_exergy",
    grids: Annotated[
        str, typer.Option("--grids", help="Comma-separated grids, coarsest first, finest last.")
    ] = "quick,reference,paper",
    publish: Annotated[
        bool,
        typer.Option(
            "--publish",
            help="Store the reference grid's error against the paper "
            "grid for exms evaluate (agents/data/reference_error.json).",
        ),
    ] = False,  # fmt: skip
    overwrite: Annotated[
        bool, typer.Option("--overwrite", help="Empty a non-empty --out folder first.")
    ] = False,
) -> None:
    """Solve each mission and objective on each grid; write convergence.csv.

    Its rows: the SOC-corrected totals, the solve times and the error against the finest
    grid."""
    from agents.cli.common import refusing
    from agents.convergence import convergence as run
    from agents.convergence import publish_reference_errors

    with refusing():
        table = run(out, missions=_items(missions), objectives=_items(objectives),
                    grids=_items(grids), overwrite=overwrite)  # fmt: skip
        shown = table.drop(columns=["unit"]).to_string(index=False, float_format="{:.6g}".format)
        typer.echo(shown)
        typer.echo(f"wrote {out / 'convergence.csv'}")
        if publish:
            from agents.inputs import InputError

            refs = [g for g in _items(grids) if Path(g).stem == "reference"]
            if not refs:
                raise InputError("grids", "--publish needs the reference grid among --grids")
            typer.echo(f"wrote {publish_reference_errors(table, refs[0])}")
