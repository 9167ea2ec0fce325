"""``exms tune-aecms``: tune the A-ECMS parameters and rewrite their config file."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from agents.cli.common import refusing


def tune_aecms(
    objectives: Annotated[
        str,
        typer.Option(
            "--objectives",
            help="Objectives separated by ';' (fuel;heat_exergy;fuel=1,heat_exergy=0.5).",
        ),
    ] = "fuel;exergy_destruction;heat_exergy",
    thermal_missions: Annotated[
        str | None,
        typer.Option(
            "--thermal-missions",
            help="Comma-separated missions of the heat term's stage (default: the module's).",
        ),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Config file to write (default: the shipped aecms.yaml)."),
    ] = None,
) -> None:
    """Tune the A-ECMS parameters per objective and write them to the config.

    s0, kp, ki_per_s, kappa_heat and t_margin_k are found by the stages of
    agents/aecms_tuning.py and written with how each was found."""
    from agents.aecms_tuning import tune_aecms as run
    from agents.policies.ecms import AECMS_CONFIG

    names = [o.strip() for o in objectives.split(";") if o.strip()]
    grids = {}
    if thermal_missions is not None:
        grids["thermal_missions"] = [m.strip() for m in thermal_missions.split(",") if m.strip()]
    with refusing({"objectives": "--objectives", "thermal_missions": "--thermal-missions"}):
        run(names, out, progress=typer.echo, **grids)
    typer.echo(f"written: {out or AECMS_CONFIG}")
