"""``exms evaluate``: every policy on every mission and objective against the DP optimum."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer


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
            "ecms, aecms, ppo, sac or FILE.zip.",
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
        str, typer.Option("--grid", help="DP reference grid: quick | paper | FILE.")
    ] = "quick",
) -> None:
    """Write results.csv, figures per mission and objective, and report.html."""
    from agents.evaluate import evaluate as run
    from agents.policies.interface import PolicyError
    from exms_gym.missions import MissionError

    mission_list = [str(cycle)] if cycle is not None else _split(missions)
    try:
        df = run(_split(policies), mission_list, _objectives(objectives), out, grid=grid)
    except (PolicyError, MissionError, ValueError) as err:
        typer.echo(f"error: {err}", err=True)
        raise typer.Exit(code=2) from None
    typer.echo(f"{len(df)} runs; results in {out / 'results.csv'}, report {out / 'report.html'}")
