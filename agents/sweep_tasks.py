"""The work of one sweep run, as a Ray worker (or the sweep's own process) does it.

:func:`execute_run` takes a run's payload (:class:`agents.sweep_spec.Run`) and returns its
record: the metrics, the wall time and where it ran, or the error that stopped it. It
never raises for a run that fails, so that a sweep goes on past it.

- ``dp``: the mission's DP problem is solved on the grid (:mod:`dp_benchmark.solver`) and
  its trajectory evaluated by the powertrain (:func:`dp_benchmark.results.summary`);
- ``evaluate``: one policy runs the mission in ``ExergyHEV-v0`` (``dp``: the DP optimum
  replayed), as :mod:`agents.evaluate` does, its cost corrected for the final SOC.

The payload carries the mission's arrays, the vehicle config and the grid's values
themselves, so that a worker on another machine needs the package but none of the
sweep's files.
"""

from __future__ import annotations

import os
import socket
import tempfile
import time
import traceback
from pathlib import Path
from typing import Any

from agents.evaluate_runs import limit_threads, powertrain_for

__all__ = ["DP_METRICS", "EVALUATE_METRICS", "RUN_COLUMNS", "TRAJECTORY_COLUMNS", "execute_run"]

DP_METRICS = (
    "fuel_kg", "exergy_destruction_mj", "heat_exergy_mj", "objective_value", "objective_unit",
    "soc_final", "t_gen_max_c", "forward_cost", "cost_to_go_initial", "solve_time_s",
    "evaluations", "storage_mb", "peak_rss_mb",
)  # fmt: skip
EVALUATE_METRICS = ("objective_value_soc_corrected", "infeasible_steps")
RUN_COLUMNS = ("status", "error", "wall_time_s", "hostname", "node_id", "pid", "finished_at")
#: the columns of a dp run's trajectory kept by a sweep with ``trajectories: true``
TRAJECTORY_COLUMNS = ("t_s", "p_gen_w", "p_batt_w", "soc", "t_gen_c", "speed_eng_rpm")


def _mission(m: dict[str, Any]):
    from exms_gym.missions.mission import Mission

    return Mission(name=m["name"], description=m["description"], provenance=m["provenance"],
                   time_s=m["time_s"], speed_mps=m["speed_mps"], grade=m["grade"],
                   aux_power_w=m["aux_power_w"])  # fmt: skip


def _dp(p: dict[str, Any]) -> dict[str, Any]:
    from dp_benchmark.problem import PowertrainStageModel
    from dp_benchmark.results import simulate, summary
    from dp_benchmark.solver import solve
    from exms_gym.demand import compute_demand

    pt = powertrain_for(p["cfg"], p["objective"], p["costs"])
    demand = compute_demand(_mission(p["mission"]), pt.cfg)
    sol = solve(PowertrainStageModel(pt, demand.p_req_w, demand.dt_s), p["grid"])
    traj = simulate(pt, demand, sol)
    summ = summary(traj, sol, mission=p["mission"]["name"], objective=p["objective"],
                   aux_power_kw=float(p["aux_kw"] or 0.0), costs=p["costs"],
                   dt_s=demand.dt_s, reference_rates=pt.maps.reference_rates())  # fmt: skip
    rec = {k: summ[k] for k in DP_METRICS}
    if p.get("trajectories"):
        rec["trajectory"] = {c: traj[c].to_numpy(float).tolist() for c in TRAJECTORY_COLUMNS}
    return rec


def _evaluate(p: dict[str, Any], folder: Path) -> dict[str, Any]:
    """One policy's run as an evaluation makes it (:func:`agents.evaluate_runs.execute_run`),
    on the payload's mission and grid written into ``folder``."""
    import pandas as pd
    import yaml

    from agents.evaluate import result_row
    from agents.evaluate_runs import PlannedRun, execute_run

    m = p["mission"]
    path = folder / f"{m['name']}.csv"
    cols = ("time_s", "speed_mps", "grade", "aux_power_w")
    pd.DataFrame({c: m[c] for c in cols}).to_csv(path, index=False)
    grid_file = folder / f"{p['grid'].name}.yaml"
    grid_file.write_text(yaml.safe_dump({k: v for k, v in p["grid"].as_dict().items()
                                         if k != "name"}))  # fmt: skip
    run = PlannedRun(str(path), m["name"], p["objective"], p["policy"])
    res = execute_run(run, p["cfg"], str(grid_file), costs=p["costs"], catch=False)
    assert res.trajectory is not None  # what could not run has raised
    row = result_row(res.trajectory, res.corrected, None, online=res.online)
    keep = ("fuel_kg", "exergy_destruction_mj", "heat_exergy_mj", "soc_final",
            "objective_value", *EVALUATE_METRICS)  # fmt: skip
    return {k: row[k] for k in keep}


def _where() -> dict[str, Any]:
    node = ""
    try:
        import ray

        if ray.is_initialized():
            node = ray.get_runtime_context().get_node_id()
    except ImportError:
        pass
    return {"hostname": socket.gethostname(), "node_id": node, "pid": os.getpid()}


def execute_run(payload: dict[str, Any]) -> dict[str, Any]:
    """Run one sweep run; its metrics and ``status: ok``, or ``status: failed`` with the
    error (its type and message, and the traceback under ``traceback``); a dp run asked
    for its trajectory returns it under ``trajectory`` (:data:`TRAJECTORY_COLUMNS`)."""
    t0 = time.perf_counter()
    threads = payload.get("num_cpus")
    if threads:
        limit_threads(threads)
    try:
        if payload["kind"] == "dp":
            rec = _dp(payload)
        else:
            with tempfile.TemporaryDirectory(prefix="exms-sweep-") as folder:
                rec = _evaluate(payload, Path(folder))
        rec.update(status="ok", error="")
    except Exception as err:  # every failure of a run is recorded, and the sweep goes on
        rec = {"status": "failed", "error": f"{type(err).__name__}: {err}",
               "traceback": traceback.format_exc()}  # fmt: skip
    rec.update(_where(), wall_time_s=time.perf_counter() - t0,
               finished_at=time.strftime("%Y-%m-%dT%H:%M:%S%z"))  # fmt: skip
    return rec
