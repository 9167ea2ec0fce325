"""DP runs, as the command line (``exms dp``) and the paper's report make them.

- :func:`solve_mission`: one mission and objective solved, its results written
  (``trajectory.csv``, ``summary.json``, figures);
- :func:`solve_problem_file`: an exported problem (``exms dp export``) solved again;
- :func:`compare`: the three objectives on one mission, each written as soon as it is
  solved and skipped on a rerun with the same inputs, with the comparison figures and
  Table 3;
- :func:`export_problem`: a problem written as plain arrays with the solver's optimal cost.

Every input is checked before the DP runs: a bad value raises
:class:`~agents.inputs.InputError` naming its argument (``grid``, ``aux_kw``, ``vehicle``,
``out``), and the output folder must be empty unless ``overwrite`` (then it is emptied
first). ``vehicle`` is a profile name, a vehicle file or a
:class:`~exms_gym.profiles.Vehicle` (:func:`exms_gym.profiles.load_vehicle`; default
``m_atv``); every summary records its name and digest (``vehicle``, ``vehicle_digest``).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from agents.inputs import (
    InputError,
    check_out_dir,
    check_out_file,
    checked,
    checked_vehicle,
    prepare_out_dir,
    resume_dir,
)
from exms_gym.cache import atomic_write, load_or_none
from exms_gym.digest import digest
from exms_gym.objectives import OBJECTIVES, check_objective

__all__ = [
    "BACKENDS",
    "COSTS",
    "Comparison",
    "checkpointing",
    "Problem",
    "build_problem",
    "compare",
    "export_problem",
    "inputs_key",
    "problem_axes",
    "solve_mission",
    "solve_problem_file",
    "solver_kernel",
]

#: the representations of the genset's running costs
COSTS = ("poly", "table")
#: the stage kernels of ``--backend`` (:func:`solver_kernel`), the default first
BACKENDS = ("auto", "lanes", "numba", "torch")


@dataclass(frozen=True)
class Problem:
    """A mission's DP problem: the powertrain, the demand, the stage model, the name, and
    the options it was built with (``vehicle``: the :class:`~exms_gym.profiles.Vehicle`)."""

    pt: Any
    demand: Any
    model: Any
    name: str
    costs: str = "poly"
    aux_kw: float | None = None
    vehicle: Any = None

    def results(self, sol: Any) -> tuple[Any, dict[str, Any]]:
        """The trajectory of a solution, simulated by the model, and its summary (with
        the vehicle's name and digest)."""
        from dp_benchmark.results import simulate, summary

        traj = simulate(self.pt, self.demand, sol)
        summ = summary(traj, sol, mission=self.name, objective=self.pt.objective,
                       aux_power_kw=float(self.aux_kw or 0.0), costs=self.costs,
                       dt_s=self.demand.dt_s,
                       reference_rates=self.pt.maps.reference_rates())  # fmt: skip
        if self.vehicle is not None:
            summ.update(self.vehicle.record())
        return traj, summ


def build_problem(
    *, mission: str | None = None, cycle: str | Path | None = None, aux_kw: float | None = None,
    objective: str = "fuel", costs: str = "poly", vehicle: Any = None,
) -> Problem:  # fmt: skip
    """The problem of a shipped ``mission`` or of a ``cycle`` CSV (exactly one of them),
    for ``vehicle`` (a profile name, a vehicle file or a ``Vehicle``; default ``m_atv``).

    Raises:
        ValueError: neither or both of ``mission`` and ``cycle`` given.
        InputError: a bad objective, costs, auxiliary load, vehicle, mission or cycle (one
            the vehicle cannot drive among them), naming the argument.
    """
    from dp_benchmark.problem import PowertrainStageModel
    from exms_gym.demand import compute_demand
    from exms_gym.missions import check_aux_power_kw, load_mission
    from exms_gym.powertrain import Powertrain

    if (mission is None) == (cycle is None):
        raise ValueError("give exactly one of a mission name or a cycle file")
    with checked("objective"):
        check_objective(objective)
    if costs not in COSTS:
        raise InputError("costs", f"unknown costs {costs!r}; expected one of {', '.join(COSTS)}")
    with checked("aux_kw"):
        check_aux_power_kw(aux_kw)
    v = checked_vehicle(vehicle)
    pt = Powertrain(v.cfg, objective=objective, costs=costs)
    source = mission if mission is not None else cycle
    assert source is not None  # one of them, checked above
    with checked("mission" if mission is not None else "cycle"):
        m = load_mission(source, aux_power_kw=aux_kw)
        demand = compute_demand(m, pt.cfg)
    name = mission if mission is not None else Path(source).stem
    model = PowertrainStageModel(pt, demand.p_req_w, demand.dt_s)
    return Problem(pt, demand, model, name, costs=costs, aux_kw=aux_kw, vehicle=v)


def problem_axes(grid: str | Path, model: Any) -> Any:
    """The DP grid ``grid`` (a shipped name or a YAML file) resolved against ``model``.

    Raises:
        InputError: an unknown grid, a bad grid file, or steps and bounds that leave
            fewer than two points on an axis (argument ``grid``).
    """
    from dp_benchmark.grid import load_grid, make_axes

    with checked("grid"):
        return make_axes(load_grid(grid), model)


def checkpointing(resume: bool = True, *key: Any):
    """The checkpoints of the DP runs: under ``$EXMS_CACHE_DIR/dp/checkpoints``, keyed by
    the problem's digest and ``key``, saved every ``$EXMS_CHECKPOINT_EVERY_S`` seconds
    (default 30) of backward pass; ``resume=False`` starts a solve over.

    Raises:
        ValueError: ``EXMS_CHECKPOINT_EVERY_S`` is not a positive number.
    """
    import math
    import os

    from dp_benchmark.checkpoint import CHECKPOINT_EVERY_S, Checkpointing
    from exms_gym.maps import cache_dir

    text = os.environ.get("EXMS_CHECKPOINT_EVERY_S", "").strip()
    try:
        every_s = float(text) if text else CHECKPOINT_EVERY_S
    except ValueError:
        every_s = math.nan
    if not (math.isfinite(every_s) and every_s > 0):
        raise ValueError(f"EXMS_CHECKPOINT_EVERY_S must be a positive number of seconds, got "
                         f"{text!r}")  # fmt: skip
    return Checkpointing(cache_dir() / "dp" / "checkpoints", resume=resume, every_s=every_s,
                         key=list(key))  # fmt: skip


def solve_mission(
    out: str | Path, *, mission: str | None = None, cycle: str | Path | None = None,
    aux_kw: float | None = None, objective: str = "fuel", grid: str = "quick",
    costs: str = "poly", progress: bool = True, overwrite: bool = False,
    resume: bool = True, backend: str = "auto", device: str = "cpu", dtype: str = "float32",
    vehicle: Any = None,
) -> dict[str, Any]:  # fmt: skip
    """Solve one problem (see :func:`build_problem`) on ``grid`` and write its
    ``trajectory.csv``, ``summary.json`` and figures into ``out``; returns the summary.
    ``backend``, ``device``, ``dtype``: the stage kernel (:func:`solver_kernel`), where it
    runs and its float type (see :func:`dp_benchmark.solver.solve`).

    The backward pass is checkpointed (:func:`checkpointing`): an interrupted solve run
    again resumes where it stopped, unless ``resume`` is ``False``.

    Raises:
        InputError: a bad input (see :func:`build_problem`, :func:`problem_axes`), or
            ``out`` a file, not writable, or not empty without ``overwrite``.
        InfeasibleProblemError: the DP finds no feasible control sequence on the grid.
        SolveInterrupted: interrupted (SIGINT); the same call resumes it.
    """
    from agents.reports.dp import write_results
    from dp_benchmark.solver import solve
    from exms_gym.maps import model_version

    check_out_dir(out, overwrite=overwrite)
    p = build_problem(mission=mission, cycle=cycle, aux_kw=aux_kw, objective=objective,
                      costs=costs, vehicle=vehicle)  # fmt: skip
    kernel = solver_kernel(backend, device, dtype)
    axes = problem_axes(grid, p.model)
    prepare_out_dir(out, overwrite=overwrite)
    ckpt = checkpointing(resume, p.pt.cfg.digest(), model_version(), p.pt.objective, costs,
                         kernel, dtype)  # fmt: skip
    sol = solve(p.model, axes, progress=progress, checkpoint=ckpt, kernel=kernel,
                device=device, dtype=dtype)  # fmt: skip
    traj, summ = p.results(sol)
    write_results(out, traj, summ)
    return summ


def solve_problem_file(
    problem: str | Path,
    out: str | Path,
    progress: bool = True,
    overwrite: bool = False,
    resume: bool = True,
    *,
    backend: str = "auto",
    device: str = "cpu",
    dtype: str = "float32",
) -> dict:
    """Solve an exported problem file; write ``p_batt_w.csv`` and ``summary.json`` (the
    optimal cost next to the one stored in the file) into ``out``; returns the summary.

    Raises:
        InputError: the file cannot be read or is not a problem (argument ``problem``),
            or ``out`` cannot be the results folder.

    Checkpointed and resumed as :func:`solve_mission`.
    """
    import numpy as np

    from dp_benchmark.export import axes_from_arrays, read_problem
    from dp_benchmark.problem import TableStageModel
    from dp_benchmark.solver import solve
    from exms_gym.digest import files_digest

    check_out_dir(out, overwrite=overwrite)
    kernel = solver_kernel(backend, device, dtype)
    with checked("problem"):
        data = read_problem(problem)
        model = TableStageModel(data)
        axes = axes_from_arrays(data)
    out = prepare_out_dir(out, overwrite=overwrite)
    ckpt = checkpointing(resume, files_digest([problem]), kernel, dtype)
    sol = solve(model, axes, progress=progress, checkpoint=ckpt, kernel=kernel, device=device,
                dtype=dtype)  # fmt: skip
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
    np.savetxt(out / "p_batt_w.csv", sol.p_batt_w, delimiter=",")
    (out / "summary.json").write_text(json.dumps(summ, indent=2))
    return summ


def solver_kernel(backend: str, device: str = "cpu", dtype: str = "float32") -> str:
    """The solver's stage kernel (``solve(kernel=...)``) for ``--backend
    auto|lanes|numba|torch`` (``auto``: the default, the faster of the two CPU kernels on the
    solve's own stages; ``lanes``: SOC rows as SIMD lanes; ``numba``: the stencil kernel,
    the same results), checked with the device and dtype before any work.

    Raises:
        InputError: an unknown backend or dtype, or a device or float64 on a CPU kernel.
    """
    if backend not in BACKENDS:
        raise InputError("backend", f"unknown backend {backend!r}; expected "
                         f"{', '.join(BACKENDS[:-1])} or {BACKENDS[-1]}")  # fmt: skip
    if dtype not in ("float32", "float64"):
        raise InputError("dtype", f"unknown dtype {dtype!r}; expected float32 or float64")
    if backend != "torch" and (device != "cpu" or dtype != "float32"):
        raise InputError("backend", f"the {backend} backend runs in float32 on the CPU, not "
                         f"{dtype} on {device!r}: give --backend torch")  # fmt: skip
    if not (device == "cpu" or device == "cuda" or device.startswith("cuda:")):
        raise InputError("device", f"unknown device {device!r}; expected cpu or cuda[:N]")
    from dp_benchmark.torch_stage import check_device

    try:
        check_device(device)
    except ValueError as err:
        raise InputError("device", f"{err}; give --device cpu") from None
    return backend


def export_problem(
    out: str | Path, *, mission: str | None = None, cycle: str | Path | None = None,
    aux_kw: float | None = None, objective: str = "fuel", grid: str = "quick",
    costs: str = "poly", progress: bool = True, vehicle: Any = None,
) -> tuple[Path, float]:  # fmt: skip
    """Write the problem as plain arrays (``.npz`` or ``.mat``, by the suffix of ``out``)
    with the solver's optimal cost on them; returns the file and that cost."""
    from dp_benchmark.export import problem_arrays, write_problem
    from dp_benchmark.problem import TableStageModel
    from dp_benchmark.solver import solve

    check_out_file(out, (".npz", ".mat"))
    p = build_problem(mission=mission, cycle=cycle, aux_kw=aux_kw, objective=objective,
                      costs=costs, vehicle=vehicle)  # fmt: skip
    axes = problem_axes(grid, p.model)
    arrays = problem_arrays(p.model, axes)
    sol = solve(TableStageModel(arrays), axes, progress=progress, store_policy=False)
    arrays["optimal_cost"] = sol.optimal_cost_grid
    return write_problem(out, arrays), sol.optimal_cost_grid


def inputs_key(p: Problem, axes: Any) -> str:
    """The key of one solve: a hash of the problem's content (the demand, which holds
    the cycle and the auxiliary load, the mission's name, the objective and costs), the
    grid's axes, the vehicle config and the DP solver's source. Equal inputs, equal key;
    an edited cycle file gives another key under the same path."""
    from dp_benchmark.source import source_digest

    return digest(np.asarray(p.demand.p_req_w), p.demand.dt_s, p.name, p.pt.objective,
                  p.pt.costs, axes.soc, axes.temp_c, axes.p_batt_w, p.pt.cfg.digest(),
                  source_digest())  # fmt: skip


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
    progress: bool = True, log: Callable[[str], None] = print, overwrite: bool = False,
    vehicle: Any = None,
) -> Comparison:  # fmt: skip
    """Solve the three objectives on one mission into ``out/<objective>/`` and draw the
    comparison (Figs. 17–24 counterparts, ``fig24_summary.png``) and ``table3.md``.

    Each objective's result is written as soon as it is solved; a rerun skips objectives
    already solved with the same inputs (:func:`inputs_key`, in their ``summary.json``).
    ``out`` may hold only an earlier comparison of the same inputs (``inputs.json``);
    one of other inputs is refused unless ``overwrite`` (then ``out`` is emptied first).
    An objective the DP refuses as infeasible is logged, left out of the figures and
    listed in Table 3.

    Raises:
        InputError: a bad input, or ``out`` holds other results and not ``overwrite``.
    """
    import pandas as pd

    from agents.reports.dp import bars, comparison_figures, table3_markdown
    from dp_benchmark.results import machine_name
    from dp_benchmark.solver import InfeasibleProblemError

    base = check_out_dir(out, overwrite=True)
    v = checked_vehicle(vehicle)
    keys = {}
    for objective in OBJECTIVES:
        p = build_problem(mission=mission, cycle=cycle, aux_kw=aux_kw, objective=objective,
                          costs=costs, vehicle=v)  # fmt: skip
        keys[objective] = inputs_key(p, problem_axes(grid, p.model))
    run_key = digest(keys)
    stamp = base / "inputs.json"
    same = stamp.is_file() and json.loads(stamp.read_text()).get("key") == run_key
    resume_dir(base, ours=same, overwrite=overwrite,
               holds="holds other results than a comparison of these inputs (a changed "
               "cycle, option or model?)")  # fmt: skip
    inputs = {"mission": mission, "cycle": None if cycle is None else str(cycle),
              "aux_kw": aux_kw, "grid": str(grid), "costs": costs, **v.record()}  # fmt: skip
    stamp.write_text(json.dumps({"key": run_key, "inputs": inputs, "keys": keys}, indent=2))
    result = Comparison()
    trajs = {}
    for objective in OBJECTIVES:
        sub = base / objective
        key = keys[objective]
        done = sub / "summary.json"
        prev = load_or_none(done, lambda f: json.loads(f.read_text()), "DP result")
        if prev is not None and prev.get("inputs_key") == key:
            summ = prev
            log(f"{objective}: already solved, skipped")
        else:
            try:
                summ = solve_mission(sub, mission=mission, cycle=cycle, aux_kw=aux_kw,
                                     objective=objective, grid=grid, costs=costs,
                                     progress=progress, overwrite=True,
                                     vehicle=v)  # fmt: skip
            except InfeasibleProblemError as err:
                result.refused[objective] = err
                log(f"{objective}: {err}")
                continue
            summ["inputs_key"] = key
            _write_json(done, summ)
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


def _write_json(path: Path, value: Any) -> None:
    text = json.dumps(value, indent=2)
    atomic_write(path, lambda f: f.write_text(text))
