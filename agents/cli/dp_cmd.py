"""``exms dp``: Dynamic Programming solves, comparisons and problem export."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import typer

app = typer.Typer(help="Dynamic Programming benchmark.", no_args_is_help=True)

_MISSION = typer.Option(None, "--mission", help="Shipped mission name (exms missions list).")
_CYCLE = typer.Option(None, "--cycle", help="Mission CSV (time_s, speed_mps, grade).")
_AUX = typer.Option(None, "--aux-kw", help="Constant auxiliary load [kW].")
_OBJ = typer.Option("fuel", "--objective", help="fuel | exergy_destruction | heat_exergy.")
_GRID = typer.Option("quick", "--grid", help="quick | paper | a grid YAML file.")
_COSTS = typer.Option("poly", "--costs", help="poly (polynomial fits) | table (raw tables).")
_PROGRESS = typer.Option(True, "--progress/--no-progress", help="Show a progress bar.")


def _problem(mission, cycle, aux_kw, objective, costs):
    from dp_benchmark.problem import PowertrainStageModel
    from exms_gym.demand import compute_demand
    from exms_gym.missions import load_mission
    from exms_gym.powertrain import Powertrain

    if (mission is None) == (cycle is None):
        raise typer.BadParameter("give exactly one of --mission or --cycle")
    m = load_mission(mission or cycle, aux_power_kw=aux_kw)
    pt = Powertrain(objective=objective, costs=costs)
    demand = compute_demand(m, pt.cfg)
    name = mission or Path(cycle).stem
    return pt, demand, PowertrainStageModel(pt, demand.p_req_w, demand.dt_s), name


def run_solve(mission, cycle, aux_kw, objective, grid, costs, out, progress=True) -> dict:
    """Solve one problem and write trajectory.csv, summary.json and figures to ``out``."""
    from dp_benchmark.grid import load_grid
    from dp_benchmark.results import simulate, summary, write_results
    from dp_benchmark.solver import solve

    pt, demand, model, name = _problem(mission, cycle, aux_kw, objective, costs)
    sol = solve(model, load_grid(grid), progress=progress)
    traj = simulate(pt, demand, sol)
    summ = summary(traj, sol, mission=name, objective=objective,
                   aux_power_kw=float(aux_kw or 0.0), costs=costs, dt_s=demand.dt_s)  # fmt: skip
    write_results(out, traj, summ)
    return summ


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
) -> None:
    """Solve one optimal-control problem by DP and write its results."""
    from rich import print as rprint

    from dp_benchmark.diagnostics import InfeasibleProblemError

    try:
        if problem is not None:
            summ = _solve_file(problem, out, progress)
        else:
            summ = run_solve(mission, cycle, aux_kw, objective, grid, costs, out, progress)
    except InfeasibleProblemError as err:
        rprint(f"[red]{err}")
        raise typer.Exit(2) from None
    rprint({k: summ[k] for k in summ if k not in ("machine", "grid")})


def _solve_file(problem: str, out: str, progress: bool) -> dict:
    import numpy as np

    from dp_benchmark.export import axes_from_arrays, read_problem
    from dp_benchmark.problem import TableStageModel
    from dp_benchmark.solver import solve

    data = read_problem(problem)
    model = TableStageModel(data)
    sol = solve(model, axes_from_arrays(data), progress=progress)
    stored = float(np.ravel(data["optimal_cost"])[0]) if "optimal_cost" in data else None
    summ = {
        "problem": str(problem),
        "optimal_cost": sol.optimal_cost_grid,
        "stored_optimal_cost": stored,
        "forward_cost": sol.forward_cost,
        "soc_final": float(sol.soc[-1]),
        "t_gen_max_c": float(sol.t_gen_c.max()),
        "solve_time_s": sol.solve_time_s,
        "grid": sol.axes.summary(model.n_stages),
    }
    Path(out).mkdir(parents=True, exist_ok=True)
    np.savetxt(Path(out) / "p_batt_w.csv", sol.p_batt_w, delimiter=",")
    (Path(out) / "summary.json").write_text(json.dumps(summ, indent=2))
    return summ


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
    from rich import print as rprint

    from dp_benchmark.export import problem_arrays, write_problem
    from dp_benchmark.grid import load_grid, make_axes
    from dp_benchmark.problem import TableStageModel
    from dp_benchmark.solver import solve

    _, _, model, _ = _problem(mission, cycle, aux_kw, objective, costs)
    axes = make_axes(load_grid(grid), model)
    arrays = problem_arrays(model, axes)
    sol = solve(TableStageModel(arrays), axes, progress=progress, store_policy=False)
    arrays["optimal_cost"] = sol.optimal_cost_grid
    path = write_problem(out, arrays)
    rprint(f"wrote {path} (optimal cost {sol.optimal_cost_grid:.6g})")


def _inputs_key(mission, cycle, aux_kw, objective, grid, costs) -> str:
    text = json.dumps([mission, cycle, aux_kw, objective, grid, costs])
    return hashlib.sha256(text.encode()).hexdigest()[:16]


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
    import pandas as pd
    from rich import print as rprint

    from dp_benchmark import figures
    from dp_benchmark.diagnostics import InfeasibleProblemError
    from dp_benchmark.results import machine_name

    if mission is None and cycle is None:
        mission = "munson"
    base = Path(out)
    base.mkdir(parents=True, exist_ok=True)
    summaries, trajs, refused = [], {}, {}
    for objective in ("fuel", "exergy_destruction", "heat_exergy"):
        sub = base / objective
        key = _inputs_key(mission, cycle, aux_kw, objective, grid, costs)
        done = sub / "summary.json"
        if done.exists() and json.loads(done.read_text()).get("inputs_key") == key:
            summ = json.loads(done.read_text())
            rprint(f"{objective}: already solved, skipped")
        else:
            try:
                summ = run_solve(mission, cycle, aux_kw, objective, grid, costs, sub, progress)
            except InfeasibleProblemError as err:
                refused[objective] = err
                rprint(f"[red]{objective}: {err}[/red]")
                continue
            summ["inputs_key"] = key
            done.write_text(json.dumps(summ, indent=2))
        summaries.append(summ)
        trajs[objective] = pd.read_csv(sub / "trajectory.csv")
    if not summaries:
        raise typer.Exit(2)
    name = summaries[0]["mission"]
    figures.comparison_figures(trajs, name, base)
    figures.bars(summaries, base / "fig24_summary.png")
    mach = machine_name()
    lines = [
        f"# Table 3 — computational time ({name}, grid {grid}, costs {costs})",
        "",
        f"Machine: {mach['cpu']}, {mach['cores']} cores, {mach['memory_gb']:.0f} GB",
        "",
        "| objective | solve time [s] | evaluations/s | fuel [kg] | X_dest [MJ] | X_heat [MJ] |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for s in summaries:
        lines.append(
            f"| {s['objective']} | {s['solve_time_s']:.1f} | {s['evaluations_per_s']:.3g} | "
            f"{s['fuel_kg']:.3f} | {s['exergy_destruction_mj']:.2f} | {s['heat_exergy_mj']:.2f} |"
        )
    for objective, err in refused.items():
        lines.append(f"| {objective} | infeasible ({err.reason} at stage {err.stage}) | | | | |")
    (base / "table3.md").write_text("\n".join(lines) + "\n")
    rprint("\n".join(lines))
