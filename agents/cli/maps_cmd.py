"""``exms maps``: component maps, operating lines and polynomial fits."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated, Any

import typer

from agents.cli.common import VEHICLE_HELP, refusing


def maps(
    out: Annotated[Path, typer.Option("--out", help="Output folder.")],
    vehicle: Annotated[str | None, typer.Option("--vehicle", help=VEHICLE_HELP)] = None,
    overwrite: Annotated[
        bool, typer.Option("--overwrite", help="Empty a non-empty --out folder first.")
    ] = False,
) -> None:
    """Write the engine, generator and operating-line maps, the fits and their figures."""
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    from agents.inputs import check_out_dir, checked_vehicle, prepare_out_dir
    from agents.reports.maps import write_maps

    console = Console()
    with refusing():
        check_out_dir(out, overwrite=overwrite)
        v = checked_vehicle(vehicle)
        cfg = v.cfg
        prepare_out_dir(out, overwrite=overwrite)
    t0 = time.perf_counter()
    with console.status("building genset maps and figures"):
        summary: dict[str, Any] = write_maps(out, cfg)
    table = Table(title="Polynomial fits of the running costs (§3.5)")
    for col in ("objective", "degree", "RMSE %", "paper RMSE %"):
        table.add_column(col)
    for obj, fit in summary["fits"].items():
        table.add_row(
            obj, str(fit["degree"]), f"{fit['rmse_pct']:.2f}", f"{fit['paper_rmse_pct']:.2f}"
        )
    console.print(table)
    console.print(
        f"P_gen range up to {summary['p_gen_max_w'] / 1e3:.0f} kW; "
        f"{len(summary['figures'])} figures; vehicle {escape(v.name)} ({v.digest}); "
        f"wrote {escape(str(out))} in {time.perf_counter() - t0:.1f} s"
    )
