"""``exms evaluate``: every policy on every mission and objective against the DP optimum."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from agents.cli.common import VEHICLE_HELP, fail, refusing


def _split(text: str) -> list[str]:
    return [s.strip() for s in text.split(",") if s.strip()]


def _objectives(text: str) -> list[str]:
    """Objectives separated by ';' (or by ',' when none of them is a weighting)."""
    if ";" in text or "=" in text:
        return [s.strip() for s in text.split(";") if s.strip()]
    return _split(text)


def evaluate(
    out: Annotated[Path, typer.Option("--out", help="Output folder.")],
    policies: Annotated[
        str,
        typer.Option(
            "--policies",
            help="Comma-separated: dp, thermostat, power_follower, "
            "ecms, aecms, ppo, sac, rl_prior, mpc, mpc_dp (settings as mpc:noise=0.2:horizon_s=60), "
            "FILE.zip (an SB3 model) or FILE.py:NAME (your own policy, see the README).",
        ),  # fmt: skip
    ] = "dp,thermostat,power_follower,ecms,aecms",
    missions: Annotated[
        str, typer.Option("--missions", help="Comma-separated shipped missions.")
    ] = "munson,munson-slope,munson-slope-aux40",
    cycle: Annotated[
        Path | None, typer.Option("--cycle", help="A mission CSV instead of --missions.")
    ] = None,
    objectives: Annotated[
        str,
        typer.Option(
            "--objectives",
            help="Comma-separated objectives; with weightings, separated by ';' "
            "(fuel;fuel=1,heat_exergy=0.5).",
        ),
    ] = "fuel,exergy_destruction,heat_exergy",
    grid: Annotated[
        str, typer.Option("--grid", help="DP reference grid: reference | quick | paper | FILE.")
    ] = "reference",
    overwrite: Annotated[
        bool,
        typer.Option(
            "--overwrite",
            help="Start over: empty a non-empty --out folder first (else a rerun of the "
            "same evaluation resumes, and a folder holding anything else is refused).",
        ),
    ] = False,
    workers: Annotated[
        int,
        typer.Option(
            "--workers",
            help="Runs at once, as Ray tasks on this machine (1: one after another, without Ray).",
        ),
    ] = 1,
    address: Annotated[
        str | None,
        typer.Option(
            "--address",
            help="Ray cluster to run on: auto | HOST:6379 | ray://HOST:10001 (files given "
            "by path must be found on every node).",
        ),
    ] = None,
    vehicle: Annotated[str | None, typer.Option("--vehicle", help=VEHICLE_HELP)] = None,
) -> None:
    """Write results.csv, figures per mission and objective, and report.html.

    Every input is checked before the first run. Each run is kept in --out as it ends,
    and the same command run again resumes where it stopped. Where the DP finds its
    reference infeasible, the other policies' results are written without gaps and the
    command ends with an error that says which (exit code 2)."""
    from agents.evaluate import evaluate as run

    mission_list = [str(cycle)] if cycle is not None else _split(missions)
    options = {"missions": "--cycle"} if cycle is not None else None
    try:
        with refusing(options):
            df = run(_split(policies), mission_list, _objectives(objectives), out, grid=grid,
                     overwrite=overwrite, resume=not overwrite, workers=workers,
                     address=address, vehicle=vehicle)  # fmt: skip
    except KeyboardInterrupt:  # the runs that ended are on disk
        typer.echo(f"interrupted; the runs that ended are kept in {out}: run the same command "
                   "again to resume", err=True)  # fmt: skip
        raise typer.Exit(130) from None
    typer.echo(f"{len(df)} runs; results in {out / 'results.csv'}, report {out / 'report.html'}")
    failed = df.attrs.get("notes", {}).get("dp_failed", {})
    if failed:
        where, why = next(iter(failed.items()))
        more = f" (and {len(failed) - 1} more, see notes.json)" if len(failed) > 1 else ""
        raise fail(f"no DP reference for {where}{more}: {why}; results.csv holds the other "
                   "policies without gaps to the DP (" + (options or {}).get("missions",
                   "--missions") + ")")  # fmt: skip
