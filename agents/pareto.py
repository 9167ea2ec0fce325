"""Pareto fronts between two objectives by weighted sums of DP optima.

For a pair (a, b) of the three terms and weights (1 − α, α), α = 0, 1/(n − 1), …, 1, each
point is the DP optimum of the weighted objective ``a=1-α,b=α`` (:mod:`exms_gym.objectives`)
on the mission; α = 0 and α = 1 are the named strategies themselves. ``front.csv`` holds
each point's weights, the three totals (fuel [kg], |X_dest,genset| and |X_heat,genset|
[MJ], from the model's tables along the optimum), SOC_f and T_gen,max, or the reason the
DP refused it, and the vehicle's profile name and configuration digest (``vehicle``,
``vehicle_digest``).

A weighted sum reaches only the points of the front that lie on its convex hull: a
non-convex stretch of the true front, if there is one, holds no optimum of any weighting
and is bridged by the chord between its ends. The figure says so.
"""

from __future__ import annotations

import json
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from exms_gym.objectives import OBJECTIVES, check_objective

__all__ = ["FRONT_COLUMNS", "front_weights", "pareto_front"]

FRONT_COLUMNS = (
    "mission", "objective", "w_first", "w_second", "fuel_kg", "exergy_destruction_mj",
    "heat_exergy_mj", "soc_final", "t_gen_max_c", "solve_time_s", "error", "vehicle",
    "vehicle_digest",
)  # fmt: skip


def front_weights(pair: tuple[str, str], points: int) -> list[tuple[float, float, str]]:
    """``points`` weightings (w_a, w_b, canonical objective name) from a alone to b alone.

    Raises:
        InputError: an unknown or repeated term (``pair``), or fewer than 2 points
            (``points``).
    """
    from agents.inputs import InputError

    a, b = pair
    for t in pair:
        if t not in OBJECTIVES:
            raise InputError("pair", f"unknown term {t!r}; expected two of {', '.join(OBJECTIVES)}")
    if a == b:
        raise InputError("pair", f"the two terms must differ, got {a!r} twice")
    if not (isinstance(points, int) and not isinstance(points, bool) and points >= 2):
        raise InputError(
            "points", f"the points of a front must be a whole number >= 2, got {points!r}"
        )
    out = []
    for alpha in np.linspace(0.0, 1.0, points):
        wa, wb = round(1.0 - float(alpha), 12), round(float(alpha), 12)
        out.append((wa, wb, check_objective({a: wa, b: wb})))
    return out


def pareto_front(
    out: str | Path, *, mission: str | None = None, cycle: str | Path | None = None,
    pair: tuple[str, str] = ("fuel", "heat_exergy"), points: int = 11, grid: str = "quick",
    costs: str = "poly", aux_kw: float | None = None, progress: bool = False,
    named: dict[str, dict[str, Any]] | None = None, overwrite: bool = False, log=print,
    vehicle: Any = None, resume: bool = True,
) -> pd.DataFrame:  # fmt: skip
    """Solve the front of ``vehicle`` (a profile name, a vehicle file or a ``Vehicle``;
    default ``m_atv``) and write ``front.csv`` and ``front.png`` into ``out``.

    ``named`` may hold the summaries of the named objectives already solved on the same
    mission, grid, costs and vehicle (``exms reproduce`` has them): their points are taken from
    there instead of solved again; the strategy outside the pair is solved too, so that all
    three are marked in the figure. The inputs and ``out`` are checked before any solve.

    Each point solved is written to ``out/points/`` at once, and each solve's backward
    pass is checkpointed (:func:`agents.dp_runs.checkpointing`). With ``resume``, a folder
    that holds a front of the same inputs (``pareto.json``: the mission's demand, the
    pair, the points, the grid, the costs, the vehicle, the model and solver sources) is
    kept and only its missing points are solved, an interrupted solve from its
    checkpoint; any other non-empty folder is emptied first with ``overwrite``, else
    refused.

    Raises:
        ValueError: a bad pair, count, mission, grid or output folder (an
            :class:`~agents.inputs.InputError` names the argument).
    """
    from agents.dp_runs import build_problem
    from agents.inputs import check_out_dir, checked, checked_vehicle
    from agents.reports.pareto import front_figure
    from agents.stamps import resume_folder, stamp
    from dp_benchmark.grid import load_grid
    from exms_gym.cache import atomic_write, load_or_none
    from exms_gym.digest import digest

    v = checked_vehicle(vehicle)
    weights = front_weights(pair, points)
    check_out_dir(out, overwrite=True)  # a file, or a folder that cannot be written
    with checked("grid"):
        g = load_grid(grid)
    # checks them
    p0 = build_problem(mission=mission, cycle=cycle, aux_kw=aux_kw, costs=costs, vehicle=v)
    name = mission if mission is not None else Path(str(cycle)).stem
    value = stamp(v.digest, part="pareto", mission=name, pair=list(pair), points=points,
                  demand=digest(np.asarray(p0.demand.p_req_w)), grid=repr(g), costs=costs,
                  aux_kw=aux_kw)  # fmt: skip
    inputs = {"mission": name, "pair": list(pair), "points": points, "grid": grid,
              "costs": costs, "aux_kw": aux_kw, **v.record()}  # fmt: skip
    out = resume_folder(out, "pareto.json", value, inputs, resume=resume, overwrite=overwrite,
                        what="front")  # fmt: skip

    def point(objective: str) -> dict[str, Any]:
        """The point's summary (``error`` where the DP refused it), solved or read back."""
        file = out / "points" / f"{digest(objective, length=16)}.json"
        hit = load_or_none(file, partial(_read_point, objective=objective), "front point",
                           "solving it again")  # fmt: skip
        if hit is None:
            hit = _solve_point(mission, cycle, aux_kw, objective, costs, v, grid, progress)
            text = json.dumps({"point": objective, "summary": hit}, indent=2)
            atomic_write(file, lambda f: f.write_text(text))
        return hit

    named = dict(named or {})
    rows = []
    for wa, wb, objective in weights:
        row: dict[str, Any] = {"mission": name, "objective": objective, "w_first": wa,
                               "w_second": wb, "error": "", **v.record()}  # fmt: skip
        summ = named.get(objective)
        if summ is None:
            summ = point(objective)
            if summ.get("error"):
                row["error"] = summ["error"]
                log(f"{objective}: {row['error']}")
                rows.append(row)
                continue
            if objective in OBJECTIVES:
                named[objective] = summ
            log(f"{objective}: fuel {summ['fuel_kg']:.4f} kg, heat {summ['heat_exergy_mj']:.3f} MJ")
        for key in ("fuel_kg", "exergy_destruction_mj", "heat_exergy_mj", "soc_final",
                    "t_gen_max_c", "solve_time_s"):  # fmt: skip
            row[key] = summ[key]
        rows.append(row)
    for objective in OBJECTIVES:  # the third strategy, to mark it too
        if objective in named:
            continue
        summ = point(objective)
        if summ.get("error"):
            log(f"{objective}: not marked, {summ['error']}")
        else:
            named[objective] = summ
    df = pd.DataFrame(rows, columns=list(FRONT_COLUMNS)).astype({"error": str})
    df.to_csv(out / "front.csv", index=False)
    front_figure(df, pair, {o: s for o, s in named.items() if o in OBJECTIVES}, out / "front.png")
    return df


def _solve_point(mission, cycle, aux_kw, objective: str, costs: str, v: Any, grid: str,
                 progress: bool) -> dict[str, Any]:  # fmt: skip
    """One point's DP solve, checkpointed: its summary, or ``{"error": ...}`` where the
    DP finds the problem infeasible."""
    from agents.dp_runs import build_problem, checkpointing
    from dp_benchmark.diagnostics import InfeasibleProblemError
    from dp_benchmark.grid import load_grid
    from dp_benchmark.solver import solve
    from exms_gym.maps import model_version

    p = build_problem(mission=mission, cycle=cycle, aux_kw=aux_kw, objective=objective,
                      costs=costs, vehicle=v)  # fmt: skip
    ckpt = checkpointing(True, p.pt.cfg.digest(), model_version(), p.pt.objective, costs,
                         "pareto")  # fmt: skip
    try:
        sol = solve(p.model, load_grid(grid), progress=progress, store_policy=False,
                    checkpoint=ckpt)  # fmt: skip
    except InfeasibleProblemError as err:
        return {"error": f"{err.verdict}: {err.reason} at stage {err.stage}"}
    return dict(p.results(sol)[1])


def _read_point(file: Path, objective: str) -> dict[str, Any]:
    from exms_gym.cache import CacheDamaged

    held = json.loads(file.read_text())
    if held.get("point") != objective:
        raise CacheDamaged(f"the file holds the point {held.get('point')!r}, not {objective!r}")
    return dict(held["summary"])
