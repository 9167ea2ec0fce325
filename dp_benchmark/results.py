"""From a DP solution to the reported numbers: the model's own simulation of the chosen
controls (the rows of ``trajectory.csv``) and their summary (``summary.json``); the files
and figures are written by the reports (``agents.reports.dp``).

The reported metrics come from :meth:`Powertrain.step` with ``terms=True`` at the
forward pass's continuous states, not from the grid. Exergy totals are magnitudes of the
genset's cumulative |X_dest| and |X_heat| in MJ; fuel in kg.
"""

from __future__ import annotations

import os
import platform
import resource
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from dp_benchmark.solver import DPSolution
from exms_gym.objectives import objective_weights, report_unit


def peak_rss_mb() -> float:
    """Peak resident memory of this process so far, in MB."""
    kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return kb / 1024.0


def machine_name() -> dict[str, Any]:
    """The CPU model, cores and memory of this machine (for Table 3)."""
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem_gb = None
    try:
        mem_gb = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 1e9
    except (ValueError, OSError):
        pass
    return {"cpu": model, "cores": os.cpu_count(), "memory_gb": mem_gb}


def simulate(pt: Any, demand: Any, sol: DPSolution) -> pd.DataFrame:
    """Per-second trajectory of the chosen controls, evaluated by the powertrain model."""
    n = sol.p_batt_w.size
    r = pt.step(
        sol.soc[:-1], sol.t_gen_c[:-1], sol.p_batt_w, demand.p_req_w[:n], demand.dt_s, terms=True
    )
    if not np.allclose(r.soc_next, sol.soc[1:], rtol=0, atol=1e-9):
        raise RuntimeError("forward pass and model simulation disagree on SOC")
    if not r.feasible.all():
        k = int(np.flatnonzero(~r.feasible)[0])
        raise RuntimeError(f"the model finds the DP control infeasible at stage {k}")
    df = pd.DataFrame(
        {
            "t_s": demand.t_s[:n],
            "speed_mps": demand.speed_mps[:n],
            "grade": demand.grade[:n],
            "p_wheel_w": demand.p_wheel_w[:n],
            "p_req_w": demand.p_req_w[:n],
            "p_gen_w": r.p_gen_w,
            "p_batt_w": sol.p_batt_w,
            "p_brake_w": r.p_brake_w,
            "soc": sol.soc[:-1],
            "t_gen_c": sol.t_gen_c[:-1],
            "speed_eng_rpm": r.speed_eng_rpm,
            "torque_eng_nm": r.torque_eng_nm,
            "fuel_g_s": r.fuel_kg_s * 1e3,
            "x_dest_genset_w": r.x_dest_genset_w,
            "x_heat_genset_w": r.x_heat_genset_w,
            "i_batt_a": r.i_batt_a,
            "i_cell_a": r.i_cell_a,
        }
    )
    for key, val in r.terms.items():
        df[key] = np.broadcast_to(val, (n,))
    return df


def summary(
    traj: pd.DataFrame, sol: DPSolution, *, mission: str, objective: str, aux_power_kw: float,
    costs: str, dt_s: float, reference_rates: dict[str, float] | None = None,
) -> dict[str, Any]:  # fmt: skip
    """The totals of a solved trajectory; ``objective_value`` is the objective's integral
    from the model's tables in its report unit (a weighting's needs ``reference_rates``,
    :meth:`exms_gym.maps.GensetMaps.reference_rates`)."""
    fuel_kg = float(traj["fuel_g_s"].sum() * dt_s / 1e3)
    dest_mj = float(np.abs(traj["x_dest_genset_w"]).sum() * dt_s / 1e6)
    heat_mj = float(np.abs(traj["x_heat_genset_w"]).sum() * dt_s / 1e6)
    totals = {"fuel": fuel_kg, "exergy_destruction": dest_mj, "heat_exergy": heat_mj}
    if objective in totals:
        value = totals[objective]
    else:
        if reference_rates is None:
            raise ValueError(f"the summary of {objective!r} needs the reference rates")
        si = {"fuel": fuel_kg, "exergy_destruction": dest_mj * 1e6, "heat_exergy": heat_mj * 1e6}
        w = objective_weights(objective)
        value = float(sum(w[t] * si[t] / reference_rates[t] for t in w))
    return {
        "mission": mission,
        "objective": objective,
        "aux_power_kw": aux_power_kw,
        "costs": costs,
        "grid": sol.axes.summary(sol.p_batt_w.size),
        "fuel_kg": fuel_kg,
        "exergy_destruction_mj": dest_mj,
        "heat_exergy_mj": heat_mj,
        "objective_value": value,
        "objective_unit": report_unit(objective)[0],
        "cost_to_go_initial": sol.optimal_cost_grid,
        "forward_cost": sol.forward_cost,
        "soc_initial": float(sol.soc[0]),
        "soc_final": float(sol.soc[-1]),
        "t_gen_max_c": float(np.max(sol.t_gen_c)),
        "p_gen_total_variation_kw": float(np.abs(np.diff(traj["p_gen_w"])).sum() / 1e3),
        "solve_time_s": sol.solve_time_s,
        "backward_time_s": sol.backward_time_s,
        "forward_time_s": sol.forward_time_s,
        "evaluations": int(sol.evaluations),
        "evaluations_per_s": sol.evaluations_per_s,
        "storage_mb": sol.storage_bytes / 1e6,
        "peak_rss_mb": peak_rss_mb(),
        "checkpoint_s": sol.timings.get("checkpoint_s", 0.0),
        "resumed_stages": int(sol.timings.get("resumed_stages", 0)),
        "kernel": sol.kernel,
        "machine": machine_name(),
    }
