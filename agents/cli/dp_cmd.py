"""``exms dp``: Dynamic Programming solves, comparisons and problem export.

The runs are :mod:`agents.dp_runs`, which check every input before solving; an invalid
input or a problem the DP refuses as infeasible (every such error is a ``ValueError``)
exits with code 2 and one line naming the option (:mod:`agents.cli.common`).
"""

from __future__ import annotations

import typer

from agents.cli.common import VEHICLE_HELP, fail, refusing

app = typer.Typer(help="Dynamic Programming benchmark.", no_args_is_help=True)

_MISSION = typer.Option(None, "--mission", help="Shipped mission name (exms missions list).")
_CYCLE = typer.Option(None, "--cycle", help="Mission CSV (time_s, speed_mps, grade).")
_AUX = typer.Option(None, "--aux-kw", help="Constant auxiliary load, kW.")
_OBJ = typer.Option(
    "fuel", "--objective",
    help="fuel | exergy_destruction | heat_exergy, or weights such as fuel=1,heat_exergy=0.5.",
)  # fmt: skip
_GRID = typer.Option("quick", "--grid", help="quick | paper | a grid YAML file.")
_COSTS = typer.Option("poly", "--costs", help="poly (polynomial fits) | table (raw tables).")
_PROGRESS = typer.Option(True, "--progress/--no-progress", help="Show a progress bar.")
_OVERWRITE = typer.Option(False, "--overwrite", help="Empty a non-empty --out folder first.")
_BACKEND = typer.Option(
    "auto", "--backend",
    help="Stage kernel: auto (the faster CPU kernel, timed on the solve) | lanes (CPU, SIMD "
    "over SOC rows) | numba (CPU, the stencil kernel) | torch.",
)  # fmt: skip
_DEVICE = typer.Option("cpu", "--device", help="Where the torch backend runs: cpu | cuda.")
_DTYPE = typer.Option("float32", "--dtype", help="float32 | float64 (float64: torch backend).")
_VEHICLE = typer.Option(None, "--vehicle", help="Vehicle: " + VEHICLE_HELP)


def _one_source(mission: str | None, cycle: str | None) -> None:
    if (mission is None) == (cycle is None):
        raise fail("give exactly one of --mission or --cycle")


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
    overwrite: bool = _OVERWRITE,
    resume: bool = typer.Option(
        True, "--resume/--no-resume", help="Resume an interrupted solve of the same problem."
    ),
    backend: str = _BACKEND,
    device: str = _DEVICE,
    dtype: str = _DTYPE,
    vehicle: str = _VEHICLE,
) -> None:
    """Solve one optimal-control problem by DP and write its results.

    The backward pass is checkpointed: interrupted (Ctrl-C, or killed), the same command
    resumes it where it stopped, to the same result; --no-resume starts over."""
    from rich import print as rprint

    from agents.dp_runs import solve_mission, solve_problem_file
    from dp_benchmark.checkpoint import SolveInterrupted

    if problem is None:
        _one_source(mission, cycle)
    elif vehicle is not None:
        raise fail("an exported --problem holds its own tables: give --vehicle with "
                   "--mission or --cycle")  # fmt: skip
    try:
        with refusing():  # InfeasibleProblemError among the errors
            if problem is not None:
                summ = solve_problem_file(problem, out, progress, overwrite=overwrite,
                                          resume=resume, backend=backend, device=device,
                                          dtype=dtype)  # fmt: skip
            else:
                summ = solve_mission(out, mission=mission, cycle=cycle, aux_kw=aux_kw,
                                     objective=objective, grid=grid, costs=costs,
                                     progress=progress, overwrite=overwrite,
                                     resume=resume, backend=backend, device=device,
                                     dtype=dtype, vehicle=vehicle)  # fmt: skip
    except SolveInterrupted as err:
        typer.echo(f"{err}; run the same command again to resume (--no-resume starts over)",
                   err=True)  # fmt: skip
        raise typer.Exit(130) from None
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
    vehicle: str = _VEHICLE,
) -> None:
    """Write the problem as plain arrays (and the solver's optimal cost on them)."""
    from agents.dp_runs import export_problem

    _one_source(mission, cycle)
    with refusing():
        path, cost = export_problem(out, mission=mission, cycle=cycle, aux_kw=aux_kw,
                                    objective=objective, grid=grid, costs=costs,
                                    progress=progress, vehicle=vehicle)  # fmt: skip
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
    overwrite: bool = typer.Option(
        False, "--overwrite", help="Empty --out first (else it may hold only these inputs' run)."
    ),
    vehicle: str = _VEHICLE,
) -> None:
    """Solve the three objectives on a mission and draw the comparison (Figs. 17–24, Table 3).

    Each objective's result is written as soon as it is solved; a rerun skips objectives
    already solved with the same inputs (the same content of the cycle file, the same
    options). A folder holding another run's results is refused unless --overwrite."""
    from agents.dp_runs import compare
    from dp_benchmark.checkpoint import SolveInterrupted

    if mission is None and cycle is None:
        mission = "munson"
    _one_source(mission, cycle)
    try:
        with refusing():  # an invalid input; refused objectives are in the result
            result = compare(out, mission=mission, cycle=cycle, aux_kw=aux_kw, grid=grid,
                             costs=costs, progress=progress, log=typer.echo,
                             overwrite=overwrite, vehicle=vehicle)  # fmt: skip
    except SolveInterrupted as err:
        typer.echo(f"{err}; run the same command again to resume", err=True)
        raise typer.Exit(130) from None
    if result.table3 is None:
        raise fail("the DP found every objective infeasible: "
                   + "; ".join(f"{o}: {e}" for o, e in result.refused.items()))  # fmt: skip
    typer.echo(result.table3)
