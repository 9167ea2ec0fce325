"""``exms missions``: list the shipped driving missions, show one (the paper's Fig. 13)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from agents.cli.common import VEHICLE_HELP, refusing

app = typer.Typer(help="Driving missions: list the shipped ones, show one.", no_args_is_help=True)


def _load(name: str, aux_kw: float | None, vehicle: str | None, plot: Path | None):
    from agents.inputs import check_out_file, checked, checked_vehicle
    from exms_gym.missions import check_aux_power_kw, load_mission

    with checked("aux_kw"):
        check_aux_power_kw(aux_kw)
    cfg = checked_vehicle(vehicle).cfg
    if plot is not None:
        check_out_file(plot, (".png", ".pdf", ".svg"), argument="plot")
    with checked("MISSION"):
        return load_mission(name, aux_power_kw=aux_kw), cfg


@app.command("list")
def list_cmd() -> None:
    """List the shipped missions with their duration, distance and description."""
    from rich.console import Console
    from rich.table import Table

    from exms_gym.missions import list_missions, load_mission

    table = Table(title="Shipped missions")
    table.add_column("name", justify="left")
    table.add_column("duration", justify="right")
    table.add_column("distance", justify="right")
    table.add_column("aux", justify="right")
    table.add_column("description", overflow="fold")
    for name in list_missions():
        m = load_mission(name)
        table.add_row(
            name,
            f"{m.duration_s / 60:.1f} min",
            f"{m.distance_m / 1e3:.1f} km",
            f"{m.aux_power_w.mean() / 1e3:.0f} kW",
            m.description.split(": ")[0],
        )
    Console().print(table)


@app.command("show")
def show(
    mission: Annotated[str, typer.Argument(help="A shipped mission name or a CSV file.")],
    plot: Annotated[
        Path | None, typer.Option("--plot", help="Write speed, grade and power to a PNG.")
    ] = None,
    aux_kw: Annotated[
        float | None, typer.Option("--aux-kw", help="Override the auxiliary load (kW).")
    ] = None,
    vehicle: Annotated[str | None, typer.Option("--vehicle", help=VEHICLE_HELP)] = None,
) -> None:
    """Print a mission's figures (duration, distance, wheel power and energy, regeneration)."""
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    from exms_gym.demand import STAT_LABELS, summarize

    with refusing():
        m, cfg = _load(mission, aux_kw, vehicle, plot)
    s = summarize(m, cfg)
    console = Console()
    # a user file's name is text, not markup: "run[2].csv" keeps its brackets
    console.print(f"[bold]{escape(m.name)}[/bold]: {escape(m.description)}")
    console.print(f"[dim]provenance: {escape(m.provenance)}[/dim]")
    table = Table(show_header=True)
    table.add_column("quantity")
    table.add_column("value", justify="right")
    label = STAT_LABELS
    rows = [
        (label["duration_s"], f"{s['duration_s']:.0f} s ({s['duration_s'] / 60:.1f} min)"),
        (label["distance_km"], f"{s['distance_km']:.2f} km"),
        (label["elevation_m"], f"{s['elevation_m']:.2f} m"),
        (label["mean_speed_kmh"], f"{s['mean_speed_kmh']:.1f} km/h"),
        (label["mean_p_wheel_kw"], f"{s['mean_p_wheel_kw']:.1f} kW"),
        (label["peak_p_wheel_kw"], f"{s['peak_p_wheel_kw']:.1f} kW"),
        *((label[k], f"{s[k]:.2f} MJ") for k in ("energy_wheel_traction_mj",
                                                  "energy_wheel_braking_mj")),
    ]  # fmt: skip
    if s["infeasible"] is None:
        rows += [
            *((label[k], f"{s[k]:.2f} MJ") for k in ("energy_regen_mj", "energy_mech_brake_mj",
                                                      "energy_motor_loss_mj", "energy_aux_mj",
                                                      "energy_req_mj")),
            ("P_req mean / peak", f"{s['mean_p_req_kw']:.1f} / {s['peak_p_req_kw']:.1f} kW"),
            (label["t_mot_max_c"], f"{s['t_mot_max_c']:.1f} °C"),
        ]  # fmt: skip
    for row in rows:
        table.add_row(*row)
    console.print(table)
    if s["infeasible"] is not None:
        console.print(f"[yellow]not feasible for this vehicle:[/yellow] {escape(s['infeasible'])}")
    if plot is not None:
        from agents.reports.missions import mission_figure

        mission_figure(m, cfg, plot)
        console.print(f"figure written to {plot}")
