"""``exms maps``: component maps, operating lines and polynomial fits."""

from __future__ import annotations

import typer


def maps(
    out: str = typer.Option(..., "--out", help="Output folder."),
    vehicle: str | None = typer.Option(None, "--vehicle", help="Vehicle YAML file."),
) -> None:
    """Write the engine, generator and operating-line maps, the fits and their figures."""
    raise typer.Exit(code=0)
