"""Evaluate online policies against the DP optimum, mission by mission and objective by objective.

Every policy runs one episode of ``ExergyHEV-v0`` per mission and objective
(:func:`agents.policies.rollout.simulate`); the DP reference is the DP's optimal P_batt
sequence (``dp_benchmark``, the quick grid by default) replayed in the same environment
(:func:`agents.policies.rollout.replay`), so that every number comes from one model.

SOC correction: a run that ends at SOC_f ≠ SOC_0 is charged (or credited) the
electrochemical energy Q_batt ∫_{SOC_f}^{SOC_0} OCV dSOC at the genset's best running cost
per electrical joule along the objective's operating line at T0
(:class:`exms_gym.soc_correction.SocCorrection`, the environment's terminal term, so the
undiscounted return equals minus the corrected cost over the reward scale). The gap is

    gap_to_dp_pct = 100 (J_policy,corrected - J_DP,corrected) / J_DP,corrected

A negative gap means the policy beat the DP *on its grid*: the quick grid's
discretization (ΔSOC 0.1 %, ΔP_batt 1 kW) costs the DP some optimality.

``results.csv`` columns: mission, objective, policy, fuel_kg, exergy_destruction_mj,
heat_exergy_mj, soc_final, objective_value, objective_value_soc_corrected (kg for fuel,
MJ for the exergy objectives), gap_to_dp_pct, wall_time_s, infeasible_steps, and the
vehicle's profile name and configuration digest (``vehicle``, ``vehicle_digest``;
``evaluate(..., vehicle=...)`` picks it, default ``m_atv``). Where the DP finds the
problem infeasible on its grid, its row is left out, the gaps are NaN and ``notes.json``
(and the report, and the returned table's ``attrs["notes"]``) say why.

Every input is checked before any run (:func:`check_inputs`): the policy names (each
known, none twice, a model file that exists), the objectives, the missions (readable,
drivable by the vehicle, no two of one name), the grid and the output folder, which must
be empty or hold an evaluation of the same inputs (then resumed: each run is written to
``runs/`` as it ends, :mod:`agents.evaluate_runs`, and only the missing ones are run);
``overwrite`` empties any other first, so that a folder never mixes two evaluations. The
runs go one after another in this process, or as Ray tasks (``workers``, ``address``).
"""

from __future__ import annotations

import json
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from agents.evaluate_runs import (
    BUILTIN_POLICIES,
    DPReference,
    PlannedRun,
    RunResult,
    dp_reference,
    execute_run,
    load_run,
    make_policy,
    save_run,
)
from agents.inputs import InputError, check_out_dir, check_workers, checked, checked_vehicle
from agents.policies.interface import PolicyError
from agents.policies.rollout import Trajectory
from exms_gym.cache import load_or_none
from exms_gym.digest import digest
from exms_gym.objectives import OBJECTIVES, check_objective, report_unit

__all__ = [
    "BUILTIN_POLICIES",
    "DPReference",
    "RESULT_COLUMNS",
    "check_inputs",
    "dp_reference",
    "evaluate",
    "make_policy",
    "result_row",
]

RESULT_COLUMNS = (
    "mission", "objective", "policy", "online", "fuel_kg", "exergy_destruction_mj", "heat_exergy_mj",
    "soc_final", "soc_deviation", "charge_sustaining", "objective_value",
    "objective_value_soc_corrected", "gap_to_dp_pct", "dp_reference_error_pct",
    "wall_time_s", "ms_per_step", "infeasible_steps", "vehicle", "vehicle_digest",
)  # fmt: skip
# ``online``: whether the run is an online result (False for the DP and for every policy
# whose ``describe()`` says ``online: False``, such as ``mpc_dp`` and ``ecms``). ``soc_deviation``: SOC_f - SOC_0; ``charge_sustaining``: |SOC_f - SOC_0| <= 0.02, what
# every policy must reach on its own (docs/modelling.md §10), not only through the SOC
# correction that the corrected objective and the gap add. ``dp_reference_error_pct``: the
# DP reference grid's own error against the paper grid, where it was measured
# (agents.convergence); a gap within it is within the reference's resolution.
# ``ms_per_step``: the policy's own time per step, deciding (the DP: its solve time per
# stage, offline). ``infeasible_steps``: steps at which no command met every constraint of Eq. (18) (the
# environment then applied the least-violating one). A policy with such steps did not run
# the mission within the model's limits, so its gap to the DP, which never violates them,
# is not a like-for-like comparison.


#: the largest |SOC_f - SOC_0| of a run called charge-sustaining (docs/modelling.md §10)
CHARGE_SUSTAINING_SOC = 0.02


def result_row(tr: Trajectory, corrected_si: float, dp_corrected_si: float | None,
               reference_error_pct: float | None = None, *, online: bool) -> dict:  # fmt: skip
    f = report_unit(tr.objective)[1]
    n = max(1, tr.p_req_w.size)
    act_s = tr.extra.get("act_time_s", tr.wall_time_s)
    deviation = tr.soc_final - float(tr.soc[0])
    gap = (
        100.0 * (corrected_si - dp_corrected_si) / dp_corrected_si
        if dp_corrected_si is not None
        else float("nan")
    )
    return {
        "mission": tr.mission,
        "objective": tr.objective,
        "policy": tr.policy,
        "online": bool(online),
        "fuel_kg": tr.fuel_kg,
        "exergy_destruction_mj": tr.exergy_destruction_mj,
        "heat_exergy_mj": tr.heat_exergy_mj,
        "soc_final": tr.soc_final,
        "soc_deviation": deviation,
        "charge_sustaining": bool(abs(deviation) <= CHARGE_SUSTAINING_SOC),
        "objective_value": tr.objective_value * f,
        "objective_value_soc_corrected": corrected_si * f,
        "gap_to_dp_pct": gap,
        "dp_reference_error_pct": (
            float("nan") if reference_error_pct is None else reference_error_pct
        ),  # fmt: skip
        "wall_time_s": tr.wall_time_s,
        "ms_per_step": 1e3 * act_s / n,
        "infeasible_steps": int(tr.extra.get("unsustainable_steps", 0)),
    }


def _check_policies(policies: list[str], objectives: list[str]) -> None:
    from agents.policies.rl import shipped_policy_dir
    from agents.policies.user import is_user_policy

    expected = f"expected some of {', '.join(BUILTIN_POLICIES)}, FILE.zip or FILE.py:NAME"
    if not policies:
        raise InputError("policies", f"no policy given; {expected}")
    for i, name in enumerate(policies):
        if name in policies[:i]:
            raise InputError("policies", f"policy {name!r} is given twice")
        if name in ("ppo", "sac", "rl_prior"):
            algo = "ppo" if name == "rl_prior" else name
            for objective in objectives:
                model = shipped_policy_dir(algo, objective) / "model.zip"
                if not model.is_file():
                    raise InputError("policies", f"no shipped {algo.upper()} model for "
                                     f"{objective} ({model})")  # fmt: skip
        elif is_user_policy(name):
            where = name.rsplit(":", 1)[0]
            if where.endswith(".py") and not Path(where).is_file():
                raise InputError("policies", f"no policy file {where}")
        elif name.endswith(".zip") or Path(name).is_dir():
            model = Path(name) if name.endswith(".zip") else Path(name) / "model.zip"
            if not model.is_file():
                raise InputError("policies", f"no trained model at {model}")
        elif ":" in name and name.partition(":")[0] in ("mpc", "mpc_dp"):
            from agents.policies.mpc import parse_mpc_name

            with checked("policies"):
                parse_mpc_name(name)
        elif name not in BUILTIN_POLICIES:
            raise InputError("policies", f"unknown policy {name!r}; {expected}")


def check_inputs(policies: list[str], missions: list[str], objectives: list[str],
                 grid: str = "reference", vehicle: Any = None) -> Any:  # fmt: skip
    """Refuse, before any run, a bad policy, mission, objective, grid or vehicle; returns
    the :class:`~exms_gym.profiles.Vehicle`.

    Raises:
        InputError: naming the argument (``policies``, ``missions``, ``objectives``,
            ``grid``, ``vehicle``); a mission the vehicle cannot drive among them.
    """
    from dp_benchmark.grid import load_grid
    from exms_gym.env_missions import check_bounds, load_demand

    if not objectives:
        raise InputError("objectives", f"no objective given; expected some of {OBJECTIVES}")
    for o in objectives:
        with checked("objectives"):
            check_objective(o)
    _check_policies(policies, objectives)
    if not missions:
        raise InputError("missions", "no mission given")
    v = checked_vehicle(vehicle)
    for mission in missions:
        with checked("missions"):
            check_bounds(*load_demand(mission, v.cfg, None))
    with checked("grid"):
        load_grid(grid)
    return v


def _policy_files(name: str, objectives: list[str]) -> list[str]:
    """The digests of the files a policy runs from (a user's file, a model, the shipped
    RL models), so that an edited one makes another evaluation."""
    from agents.policies.rl import shipped_policy_dir
    from agents.policies.user import is_user_policy

    if name in ("ppo", "sac", "rl_prior"):
        algo = "ppo" if name == "rl_prior" else name
        folders = [shipped_policy_dir(algo, o) for o in objectives]
        files = [f / n for f in folders for n in ("model.zip", "meta.json")]
    elif is_user_policy(name):
        files = [Path(name.rsplit(":", 1)[0])]
    elif name.endswith(".zip"):
        files = [Path(name)]
    elif Path(name).is_dir():
        files = [Path(name) / "model.zip", Path(name) / "meta.json"]
    else:
        files = []
    return [digest(f.read_bytes()) for f in files if f.is_file()]


def _plan(policies: list[str], missions: list[str], objectives: list[str], v: Any,
          grid: str) -> tuple[list[PlannedRun], str]:  # fmt: skip
    """Every run of an evaluation, in the order of its results (objective, mission, then
    the DP and the policies as given), and the digest of its inputs (its stamp)."""
    from agents.stamps import stamp
    from dp_benchmark.grid import load_grid
    from exms_gym.env_missions import load_demand

    names: dict[str, tuple[str, str]] = {}
    for m in missions:
        name, p_req = load_demand(m, v.cfg, None)[:2]
        other = next((k for k, (n, _) in names.items() if n == name), None)
        if other is not None:
            raise InputError("missions", f"{other} and {m} are both named {name!r}: an "
                             "evaluation files its results by the mission's name")  # fmt: skip
        names[m] = (name, digest(np.asarray(p_req)))
    order = (["dp"] if "dp" in policies else []) + [p for p in policies if p != "dp"]
    runs = [PlannedRun(m, names[m][0], o, p) for o in objectives for m in missions for p in order]
    value = stamp(v.digest, part="evaluate", objectives=objectives, grid=repr(load_grid(grid)),
                  missions=[names[m] for m in missions],
                  policies=[(p, _policy_files(p, objectives)) for p in order])  # fmt: skip
    return runs, value


def evaluate(
    policies: list[str],
    missions: list[str],
    objectives: list[str],
    out: str | Path,
    *,
    grid: str = "reference",
    figures: bool = True,
    progress: bool = True,
    overwrite: bool = False,
    resume: bool = True,
    workers: int = 1,
    address: str | None = None,
    vehicle: Any = None,
):
    """Run every policy on every mission and objective of ``vehicle`` (a profile name, a
    vehicle file or a ``Vehicle``; default ``m_atv``); write results.csv, leaderboard.csv
    (:func:`agents.reports.leaderboard.leaderboard`), trajectories, figures and report.html
    into ``out``. Returns the results as a DataFrame, whose
    ``attrs["notes"]`` is ``notes.json`` (with ``dp_failed``: the DP references the DP
    found infeasible, their gaps left NaN).

    Each run is written to ``out/runs/`` as it ends (:mod:`agents.evaluate_runs`). With
    ``resume``, a folder that holds an evaluation of the same inputs (``evaluation.json``:
    the policies and their files, the missions' demand, the objectives, the grid, the
    vehicle, the model and solver sources) is kept and only its missing runs are run; any
    other non-empty folder is emptied first with ``overwrite``, else refused.

    ``workers`` > 1 runs the runs as Ray tasks on a local Ray of that many cores (one
    core each, the DP's memory asked for); ``address`` joins a running Ray cluster
    instead, on whose every node the package, and any mission, grid or policy file given
    by path, must be found at the same path.

    Raises:
        InputError: a bad input (:func:`check_inputs`, ``workers``, an ``address`` at
            which no cluster answers), two missions of one name, or ``out`` is a file,
            cannot be written, or holds something else.
        PolicyError: a model or policy file the user named, or a shipped RL model, that
            cannot run (the runs done so far are kept for a rerun).
    """
    import pandas as pd

    from agents.reports.leaderboard import leaderboard
    from agents.stamps import resume_folder

    check_out_dir(out, overwrite=True)  # a file, or a folder that cannot be written
    v = check_inputs(policies, missions, objectives, grid, vehicle)
    check_workers(workers)
    if address is not None:
        from agents.ray_runtime import check_reachable

        with checked("address"):
            check_reachable(address)
    objectives = [check_objective(o) for o in objectives]
    runs, value = _plan(policies, missions, objectives, v, grid)
    inputs = {"policies": policies, "missions": missions, "objectives": objectives,
              "grid": grid, **v.record()}  # fmt: skip
    out = resume_folder(out, "evaluation.json", value, inputs, resume=resume,
                        overwrite=overwrite, what="evaluation")  # fmt: skip
    results: dict[str, RunResult] = {}
    for r in runs:
        hit = load_or_none(out / "runs" / f"{r.key}.npz", partial(load_run, run=r),
                           "evaluation run", "running it again")  # fmt: skip
        if hit is not None:
            results[r.key] = hit
    shown: set[str] = set(results) if progress else set()
    cells = _cells(runs)

    def finished(r: PlannedRun, res: RunResult) -> None:
        if res.status == "failed" and res.fatal:
            raise PolicyError(res.error)
        save_run(out / "runs" / f"{r.key}.npz", r, res)
        results[r.key] = res
        if progress:
            _show(cells, results, shown, v, grid)

    todo = [r for r in runs if r.key not in results]
    if todo and workers == 1 and address is None:
        powertrains: dict[str, Any] = {}
        for r in todo:
            finished(r, execute_run(r, v.cfg, grid, powertrains=powertrains))
    elif todo:
        _on_ray(todo, v, grid, workers, address, finished)
    rows, notes, trajs = _assemble(cells, results, v, grid)
    df = pd.DataFrame(rows, columns=list(RESULT_COLUMNS))
    df.attrs["notes"] = notes
    for (name, objective), done_runs in trajs.items():
        _save_trajectories(out / "trajectories" / f"{name}_{objective}.npz", done_runs)
    df.to_csv(out / "results.csv", index=False)
    leaderboard(df).to_csv(out / "leaderboard.csv", index=False)
    (out / "notes.json").write_text(json.dumps(notes, indent=2))
    if figures:
        from agents.reports.evaluation import write_report

        write_report(out, df, trajs, notes)
    return df


def _on_ray(todo: list[PlannedRun], v: Any, grid: str, workers: int, address: str | None,
            finished) -> None:  # fmt: skip
    """The runs as Ray tasks, one core each, spread over the nodes, ``finished`` called as
    each comes back."""
    from agents.ray_runtime import ray_session, wait_each
    from agents.sweep_spec import BASE_MEMORY_BYTES, run_memory_bytes
    from dp_benchmark.grid import load_grid
    from exms_gym.env_missions import load_demand

    g = load_grid(grid)
    with ray_session(address, workers) as ray:
        remote = ray.remote(execute_run)
        pending = {}
        for r in todo:
            mem = BASE_MEMORY_BYTES
            if r.policy == "dp":
                n = load_demand(r.mission, v.cfg, None)[1].size
                mem = run_memory_bytes(g, v.cfg, n, store_policy=False)
            opts = {"num_cpus": 1, "memory": mem, "max_retries": 1, "scheduling_strategy": "SPREAD"}
            ref = remote.options(**opts).remote(r, v.cfg, grid, 1)
            pending[ref] = r
        wait_each(ray, pending, lambda r, ref: finished(r, ray.get(ref)))


def _cells(runs: list[PlannedRun]) -> list[list[PlannedRun]]:
    """The runs grouped by mission and objective, in their order."""
    cells: dict[tuple[str, str], list[PlannedRun]] = {}
    for r in runs:
        cells.setdefault((r.name, r.objective), []).append(r)
    return list(cells.values())


def _cell_rows(cell: list[PlannedRun], results: dict[str, RunResult], v: Any, grid: str,
               notes: dict[str, Any] | None = None) -> list[tuple[PlannedRun, dict, Trajectory]]:  # fmt: skip
    """The rows of one mission and objective from the runs done so far, the DP's first;
    its failures go into ``notes``."""
    from agents.reference_errors import reference_error

    name, objective = cell[0].name, cell[0].objective
    notes = {} if notes is None else notes
    dp = results.get(cell[0].key) if cell[0].policy == "dp" else None
    dp_j = dp.corrected if dp is not None and dp.status == "ok" else None
    if dp is not None and dp.status == "dp_failed":
        notes.setdefault("dp_failed", {})[f"{name}/{objective}"] = dp.error
    ref_err = reference_error(name, objective, v.digest, grid)
    out = []
    for r in cell:
        res = results.get(r.key)
        if res is None:
            continue
        if res.status == "failed":
            notes.setdefault("failed", {})[f"{name}/{objective}/{r.policy}"] = res.error
        if res.status != "ok" or res.trajectory is None:
            continue
        tr = res.trajectory
        out.append((r, result_row(tr, res.corrected, dp_j, ref_err, online=res.online), tr))
        if res.tuned:
            notes.setdefault("tuned", {})[f"{name}/{objective}/{tr.policy}"] = res.tuned
    return out


def _assemble(cells: list[list[PlannedRun]], results: dict[str, RunResult], v: Any, grid: str):
    """The rows, notes and trajectories of the runs, in the order of ``cells``."""
    rows: list[dict] = []
    notes: dict[str, Any] = {"grid": grid, "tuned": {}, **v.record()}
    trajs: dict[tuple[str, str], list[Trajectory]] = {}
    for cell in cells:
        done_rows = _cell_rows(cell, results, v, grid, notes)
        rows += [row for _, row, _ in done_rows]
        if done_rows:
            trajs[(cell[0].name, cell[0].objective)] = [tr for _, _, tr in done_rows]
    for row in rows:
        row.update(v.record())
    return rows, notes, trajs


def _show(cells: list[list[PlannedRun]], results: dict[str, RunResult], shown: set[str],
          v: Any, grid: str) -> None:  # fmt: skip
    """Print the runs that have ended and not been shown, once their DP reference (the
    gap's base) is in."""
    for cell in cells:
        if cell[0].policy == "dp" and cell[0].key not in results:
            continue
        new = {r.key for r in cell if r.key in results and r.key not in shown}
        if not new:
            continue
        shown.update(new)
        dp = results.get(cell[0].key)
        if cell[0].key in new and dp is not None and dp.status == "dp_failed":
            print(f"{cell[0].name:>20} {cell[0].objective:>18}              dp: failed: "
                  f"{dp.error}")  # fmt: skip
        for r, row, _ in _cell_rows(cell, results, v, grid):
            if r.key in new and r.policy != "dp":
                print(_progress_line(row))


def _progress_line(r: dict[str, Any]) -> str:
    """One run in a line: its corrected objective, its gap with the reference's own error,
    and a flag where it did not sustain the charge or broke a limit."""
    gap = r["gap_to_dp_pct"]
    shown = f"gap {gap:+.2f} %" if np.isfinite(gap) else "no gap (no DP reference)"
    text = (f"{r['mission']:>20} {r['objective']:>18} {r['policy']:>15}: "
            f"{r['objective_value_soc_corrected']:.4f}, {shown}")  # fmt: skip
    if np.isfinite(gap) and np.isfinite(r["dp_reference_error_pct"]):
        text += f" (reference ±{r['dp_reference_error_pct']:.2f} %)"
    text += f", {r['ms_per_step']:.2f} ms/step"
    if not r["charge_sustaining"]:
        text += f"; NOT charge-sustaining (SOC_f - SOC_0 = {r['soc_deviation']:+.3f})"
    if r["infeasible_steps"]:
        text += f"; {r['infeasible_steps']} infeasible steps"
    return text


def _save_trajectories(file: Path, runs: list[Trajectory]) -> None:
    file.parent.mkdir(parents=True, exist_ok=True)
    arrays = {}
    for tr in runs:
        for key in ("p_req_w", "p_gen_w", "p_batt_w", "soc", "t_gen_c", "cost"):
            arrays[f"{tr.policy}__{key}"] = getattr(tr, key)
    np.savez_compressed(file, **arrays)
