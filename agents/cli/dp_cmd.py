"""``exms dp``: Dynamic Programming solves, comparisons and problem export.

The runs are :mod:`agents.dp_runs`; an invalid input or a problem the DP refuses as
infeasible (every such error is a ``ValueError``) exits with code 2 and its message.
"""

from __future__ import annotations

import typer

app = typer.Typer(help="Dynamic Programming benchmark.", no_args_is_help=True)

_MISSION = typer.Option(None, "--mission", help="Shipped mission name (exms missions list).")
_CYCLE = typer.Option(None, "--cycle", help="Mission CSV (time_s, speed_mps, grade).")
_AUX = typer.Option(None, "--aux-kw", help="Constant auxiliary load [kW].")
_OBJ = typer.Option("fuel", "--objective", help="fuel | exergy_destruction | heat_exergy.")
_GRID = typer.Option("quick", "--grid", help="quick | paper | a grid YAML file.")
_COSTS = typer.Option("poly", "--costs", help="poly (polynomial fits) | table (raw tables).")
_PROGRESS = typer.Option(True, "--progress/--no-progress", help="Show a progress bar.")
_BACKEND = typer.Option("numba", "--backend", help="Stage kernel: numba | torch.")
_DEVICE = typer.Option("cpu", "--device", help="Where the torch backend runs: cpu | cuda.")
_DTYPE = typer.Option("float32", "--dtype", help="float32 | float64 (float64: torch backend).")


def _one_source(mission: str | None, cycle: str | None) -> None:
    if (mission is None) == (cycle is None):
        raise typer.BadParameter("give exactly one of --mission or --cycle")


def _fail(err: Exception) -> typer.Exit:
    typer.echo(f"error: {err}", err=True)
    return typer.Exit(2)


@app.command("solve")
def solve_cmd(
    mission: str = _MISSION,
    cycle: str = _CYCLE,
    aux_kw: float = _AUX,
    objective: str = _OBJ,
    grid: str = _GRID,
    costs: str = _COSTS,
    problem: str = typer.Option(None, "--problem", help="Solve an exported problem file."),
    out: str = typer.Option("reports/dp", "--out", help="Output folder."),
    progress: bool = _PROGRESS,
    backend: str = _BACKEND,
    device: str = _DEVICE,
    dtype: str = _DTYPE,
) -> None:
    """Solve one optimal-control problem by DP and write its results."""
    from rich import print as rprint

    from agents.dp_runs import solve_mission, solve_problem_file

    if problem is None:
        _one_source(mission, cycle)
    try:
        if problem is not None:
            summ = solve_problem_file(problem, out, progress, backend=backend, device=device,
                                      dtype=dtype)  # fmt: skip
        else:
            summ = solve_mission(out, mission=mission, cycle=cycle, aux_kw=aux_kw,
                                 objective=objective, grid=grid, costs=costs,
                                 progress=progress, backend=backend, device=device,
                                 dtype=dtype)  # fmt: skip
    except ValueError as err:  # InfeasibleProblemError among them
        raise _fail(err) from None
    rprint({k: summ[k] for k in summ if k not in ("machine", "grid")})


@app.command("export")
def export_cmd(
    mission: str = _MISSION,
    cycle: str = _CYCLE,
    aux_kw: float = _AUX,
    objective: str = _OBJ,
    grid: str = _GRID,
    costs: str = _COSTS,
    out: str = typer.Option(..., "--out", help="FILE.npz or FILE.mat"),
    progress: bool = _PROGRESS,
) -> None:
    """Write the problem as plain arrays (and the solver's optimal cost on them)."""
    from agents.dp_runs import export_problem

    _one_source(mission, cycle)
    try:
        path, cost = export_problem(out, mission=mission, cycle=cycle, aux_kw=aux_kw,
                                    objective=objective, grid=grid, costs=costs,
                                    progress=progress)  # fmt: skip
    except ValueError as err:
        raise _fail(err) from None
    typer.echo(f"wrote {path} (optimal cost {cost:.6g})")


@app.command("compare")
def compare_cmd(
    mission: str = typer.Option(None, "--mission", help="Shipped mission (default munson)."),
    cycle: str = _CYCLE,
    aux_kw: float = _AUX,
    grid: str = _GRID,
    costs: str = _COSTS,
    out: str = typer.Option("reports/dp/compare", "--out"),
    progress: bool = _PROGRESS,
) -> None:
    """Solve the three objectives on a mission and draw the comparison (Figs. 17–24, Table 3).

    Each objective's result is written as soon as it is solved; a rerun skips objectives
    already solved with the same inputs."""
    from agents.dp_runs import compare

    if mission is None and cycle is None:
        mission = "munson"
    _one_source(mission, cycle)
    try:
        result = compare(out, mission=mission, cycle=cycle, aux_kw=aux_kw, grid=grid,
                         costs=costs, progress=progress, log=typer.echo)  # fmt: skip
    except ValueError as err:  # an invalid input; refused objectives are in the result
        raise _fail(err) from None
    if result.table3 is None:
        raise typer.Exit(2)
    typer.echo(result.table3)
