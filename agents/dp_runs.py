"""DP runs, as the command line (``exms dp``) and the paper's report make them.

- :func:`solve_mission`: one mission and objective solved, its results written
  (``trajectory.csv``, ``summary.json``, figures);
- :func:`solve_problem_file`: an exported problem (``exms dp export``) solved again;
- :func:`compare`: the three objectives on one mission, each written as soon as it is
  solved and skipped on a rerun with the same inputs, with the comparison figures and
  Table 3;
- :func:`export_problem`: a problem written as plain arrays with the solver's optimal cost.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from exms_gym.digest import digest
from exms_gym.objectives import OBJECTIVES

__all__ = [
    "Comparison",
    "Problem",
    "build_problem",
    "compare",
    "export_problem",
    "inputs_key",
    "solve_mission",
    "solve_problem_file",
    "solver_kernel",
]


@dataclass(frozen=True)
class Problem:
    """A mission's DP problem: the powertrain, the demand, the stage model, the name."""

    pt: Any
    demand: Any
    model: Any
    name: str


def build_problem(
    *, mission: str | None = None, cycle: str | Path | None = None, aux_kw: float | None = None,
    objective: str = "fuel", costs: str = "poly",
) -> Problem:  # fmt: skip
    """The problem of a shipped ``mission`` or of a ``cycle`` CSV (exactly one of them).

    Raises:
        ValueError: neither or both of ``mission`` and ``cycle`` given (and the errors of
            the mission, the objective or the costs).
    """
    from dp_benchmark.problem import PowertrainStageModel
    from exms_gym.demand import compute_demand
    from exms_gym.missions import load_mission
    from exms_gym.powertrain import Powertrain

    if (mission is None) == (cycle is None):
        raise ValueError("give exactly one of a mission name or a cycle file")
    source = mission if mission is not None else cycle
    assert source is not None  # one of them, checked above
    m = load_mission(source, aux_power_kw=aux_kw)
    pt = Powertrain(objective=objective, costs=costs)
    demand = compute_demand(m, pt.cfg)
    name = mission if mission is not None else Path(source).stem
    return Problem(pt, demand, PowertrainStageModel(pt, demand.p_req_w, demand.dt_s), name)


def solve_mission(
    out: str | Path, *, mission: str | None = None, cycle: str | Path | None = None,
    aux_kw: float | None = None, objective: str = "fuel", grid: str = "quick",
    costs: str = "poly", progress: bool = True, backend: str = "numba", device: str = "cpu",
    dtype: str = "float32",
) -> dict[str, Any]:  # fmt: skip
    """Solve one problem (see :func:`build_problem`) on ``grid`` and write its
    ``trajectory.csv``, ``summary.json`` and figures into ``out``; returns the summary.
    ``backend``, ``device``, ``dtype``: the stage kernel (:func:`solver_kernel`), where it
    runs and its float type (see :func:`dp_benchmark.solver.solve`).

    Raises:
        InfeasibleProblemError: the DP finds no feasible control sequence on the grid.
    """
    from agents.reports.dp import write_results
    from dp_benchmark.grid import load_grid
    from dp_benchmark.results import simulate, summary
    from dp_benchmark.solver import solve

    p = build_problem(mission=mission, cycle=cycle, aux_kw=aux_kw, objective=objective,
                      costs=costs)  # fmt: skip
    sol = solve(p.model, load_grid(grid), progress=progress, kernel=solver_kernel(backend),
                device=device, dtype=dtype)  # fmt: skip
    traj = simulate(p.pt, p.demand, sol)
    summ = summary(traj, sol, mission=p.name, objective=objective,
                   aux_power_kw=float(aux_kw or 0.0), costs=costs, dt_s=p.demand.dt_s)  # fmt: skip
    write_results(out, traj, summ)
    return summ


def solve_problem_file(
    problem: str | Path, out: str | Path, progress: bool = True, *, backend: str = "numba",
    device: str = "cpu", dtype: str = "float32",
) -> dict:  # fmt: skip
    """Solve an exported problem file; write ``p_batt_w.csv`` and ``summary.json`` (the
    optimal cost next to the one stored in the file) into ``out``; returns the summary."""
    import numpy as np

    from dp_benchmark.export import axes_from_arrays, read_problem
    from dp_benchmark.problem import TableStageModel
    from dp_benchmark.solver import solve

    data = read_problem(problem)
    model = TableStageModel(data)
    sol = solve(model, axes_from_arrays(data), progress=progress, kernel=solver_kernel(backend),
                device=device, dtype=dtype)  # fmt: skip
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
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    np.savetxt(out / "p_batt_w.csv", sol.p_batt_w, delimiter=",")
    (out / "summary.json").write_text(json.dumps(summ, indent=2))
    return summ


def solver_kernel(backend: str) -> str:
    """The solver's stage kernel (``solve(kernel=...)``) for ``--backend numba|torch``.

    Raises:
        ValueError: an unknown backend.
    """
    if backend not in ("numba", "torch"):
        raise ValueError(f"unknown backend {backend!r}; expected numba or torch")
    return backend


def export_problem(
    out: str | Path, *, mission: str | None = None, cycle: str | Path | None = None,
    aux_kw: float | None = None, objective: str = "fuel", grid: str = "quick",
    costs: str = "poly", progress: bool = True,
) -> tuple[Path, float]:  # fmt: skip
    """Write the problem as plain arrays (``.npz`` or ``.mat``, by the suffix of ``out``)
    with the solver's optimal cost on them; returns the file and that cost."""
    from dp_benchmark.export import problem_arrays, write_problem
    from dp_benchmark.grid import load_grid, make_axes
    from dp_benchmark.problem import TableStageModel
    from dp_benchmark.solver import solve

    p = build_problem(mission=mission, cycle=cycle, aux_kw=aux_kw, objective=objective,
                      costs=costs)  # fmt: skip
    axes = make_axes(load_grid(grid), p.model)
    arrays = problem_arrays(p.model, axes)
    sol = solve(TableStageModel(arrays), axes, progress=progress, store_policy=False)
    arrays["optimal_cost"] = sol.optimal_cost_grid
    return write_problem(out, arrays), sol.optimal_cost_grid


def inputs_key(mission, cycle, aux_kw, objective, grid, costs) -> str:
    """The key of one solve of :func:`compare`: equal inputs, equal key."""
    return digest([mission, cycle, aux_kw, objective, grid, costs])


@dataclass
class Comparison:
    """What :func:`compare` made: the summaries solved (or loaded), the objectives the DP
    refused with their errors, the figures and Table 3 (Markdown; ``None`` if nothing was
    solved)."""

    mission: str | None = None
    summaries: list[dict[str, Any]] = field(default_factory=list)
    refused: dict[str, Exception] = field(default_factory=dict)
    figures: list[Path] = field(default_factory=list)
    table3: str | None = None


def compare(
    out: str | Path, *, mission: str | None = None, cycle: str | Path | None = None,
    aux_kw: float | None = None, grid: str = "quick", costs: str = "poly",
    progress: bool = True, log: Callable[[str], None] = print,
) -> Comparison:  # fmt: skip
    """Solve the three objectives on one mission into ``out/<objective>/`` and draw the
    comparison (Figs. 17–24 counterparts, ``fig24_summary.png``) and ``table3.md``.

    Each objective's result is written as soon as it is solved; a rerun skips objectives
    already solved with the same inputs (the key in their ``summary.json``). An objective
    the DP refuses as infeasible is logged, left out of the figures and listed in Table 3.
    """
    import pandas as pd

    from agents.reports.dp import bars, comparison_figures, table3_markdown
    from dp_benchmark.results import machine_name
    from dp_benchmark.solver import InfeasibleProblemError

    base = Path(out)
    base.mkdir(parents=True, exist_ok=True)
    result = Comparison()
    trajs = {}
    for objective in OBJECTIVES:
        sub = base / objective
        key = inputs_key(mission, cycle, aux_kw, objective, grid, costs)
        done = sub / "summary.json"
        if done.exists() and json.loads(done.read_text()).get("inputs_key") == key:
            summ = json.loads(done.read_text())
            log(f"{objective}: already solved, skipped")
        else:
            try:
                summ = solve_mission(sub, mission=mission, cycle=cycle, aux_kw=aux_kw,
                                     objective=objective, grid=grid, costs=costs,
                                     progress=progress)  # fmt: skip
            except InfeasibleProblemError as err:
                result.refused[objective] = err
                log(f"{objective}: {err}")
                continue
            summ["inputs_key"] = key
            done.write_text(json.dumps(summ, indent=2))
        result.summaries.append(summ)
        trajs[objective] = pd.read_csv(sub / "trajectory.csv")
    if not result.summaries:
        return result
    result.mission = result.summaries[0]["mission"]
    result.figures = comparison_figures(trajs, result.mission, base)
    result.figures.append(bars(result.summaries, base / "fig24_summary.png"))
    result.table3 = table3_markdown(result.summaries, result.refused, mission=result.mission,
                                    grid=grid, costs=costs, machine=machine_name())  # fmt: skip
    (base / "table3.md").write_text(result.table3)
    return result
