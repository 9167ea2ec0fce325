"""``exms pareto``: the front between two objectives by weighted sums of DP optima."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from agents.cli.common import VEHICLE_HELP


def pareto(
    out: Annotated[Path, typer.Option("--out", help="Output folder.")],
    mission: Annotated[str | None, typer.Option("--mission", help="Shipped mission.")] = None,
    cycle: Annotated[Path | None, typer.Option("--cycle", help="Mission CSV.")] = None,
    pair: Annotated[
        str, typer.Option("--pair", help="Two of fuel, exergy_destruction, heat_exergy.")
    ] = "fuel,heat_exergy",
    points: Annotated[int, typer.Option("--points", help="Weightings from one to the other.")] = 11,
    grid: Annotated[str, typer.Option("--grid", help="quick | paper | a grid YAML.")] = "quick",
    costs: Annotated[str, typer.Option("--costs", help="poly | table.")] = "poly",
    aux_kw: Annotated[float | None, typer.Option("--aux-kw", help="Auxiliary load, kW.")] = None,
    overwrite: Annotated[
        bool,
        typer.Option(
            "--overwrite",
            help="Start over: empty a non-empty --out folder first (else a rerun of the "
            "same front resumes, and a folder holding anything else is refused).",
        ),
    ] = False,
    vehicle: Annotated[str | None, typer.Option("--vehicle", help=VEHICLE_HELP)] = None,
) -> None:
    """Write front.csv (weights, the three totals, SOC_f, T_gen,max) and front.png.

    Each point is kept in --out as it is solved, and the same command run again resumes
    (an interrupted solve from its checkpoint)."""
    from agents.cli.common import refusing
    from agents.inputs import InputError
    from agents.pareto import pareto_front
    from dp_benchmark.checkpoint import SolveInterrupted

    terms = tuple(t.strip() for t in pair.split(",") if t.strip())
    try:
        with refusing({"aux_kw": "--aux-kw"}):
            if len(terms) != 2:
                raise InputError("pair", f"two terms separated by a comma, got {pair!r}")
            df = pareto_front(out, mission=mission, cycle=cycle, pair=(terms[0], terms[1]),
                              points=points, grid=grid, costs=costs, aux_kw=aux_kw,
                              overwrite=overwrite, resume=not overwrite,
                              vehicle=vehicle)  # fmt: skip
    except SolveInterrupted as err:  # the points solved are kept, the solve checkpointed
        typer.echo(f"{err}; run the same command again to resume", err=True)
        raise typer.Exit(130) from None
    typer.echo(df.drop(columns=["mission", "vehicle_digest"]).to_string(index=False))
    typer.echo(f"wrote {out / 'front.csv'} and {out / 'front.png'}")
