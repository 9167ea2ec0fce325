"""The forward pass: the optimal trajectory at continuous state against the stored cost-to-go.

From the continuous initial state, at every stage every control is evaluated at the
actual state and the one minimizing c_k·dt + J_{k+1} (interpolated) is applied; the state
follows the model's continuous dynamics, not the grid. Controls whose next state stays
below the backward pass's viable T_gen bound are preferred, and a dead end met anyway is
undone by bounded backtracking (:func:`forward_pass`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from dp_benchmark.diagnostics import InfeasibleProblemError, coarse_grid_error, dead_end_error
from dp_benchmark.grid import GridAxes
from dp_benchmark.kernels import INFEASIBLE, axis_index_weight, interp_cost_to_go
from dp_benchmark.problem import StageModel
from exms_gym.reasons import Reason

__all__ = ["VIABLE_MARGIN", "forward_pass", "initial_cost_to_go", "viable_next"]

# The forward pass keeps this fraction of a T cell below the viable T_gen bound: the bound
# is exact only up to its interpolation (linear in T' between grid temperatures and in SOC
# between rows), errors of a few thousandths of a kelvin that add up while a trajectory
# rides it; 0.02 K on the quick grid costs nothing measurable.
VIABLE_MARGIN = 0.01


def initial_cost_to_go(model: StageModel, axes: GridAxes, j0: np.ndarray) -> float:
    """J_0 interpolated bilinearly at the continuous initial state."""
    si, sw, _ = axis_index_weight(np.array([model.soc_initial]), axes.soc[0],
                                  axes.soc[1] - axes.soc[0], axes.soc.size)  # fmt: skip
    ti, tw, _ = axis_index_weight(np.array([model.t_gen_initial_c]), axes.temp_c[0],
                                  axes.temp_c[1] - axes.temp_c[0], axes.temp_c.size)  # fmt: skip
    return float(interp_cost_to_go(j0, si, sw, ti, tw)[0])


def viable_next(
    t_viable: np.ndarray, soc_ax: np.ndarray, soc_next: np.ndarray, t_next: np.ndarray
) -> np.ndarray:
    """How far each next state lies below the viable T_gen bound of its stage [K] (negative:
    past it), the bound read between its two SOC neighbours as in the backward pass."""
    n_s = soc_ax.size
    si, sw, son = axis_index_weight(soc_next, soc_ax[0], soc_ax[1] - soc_ax[0], n_s)
    b0, b1 = t_viable[si], t_viable[np.minimum(si + 1, n_s)]
    both = np.isfinite(b0) & np.isfinite(b1)
    with np.errstate(invalid="ignore"):
        lin = (1.0 - sw) * b0 + sw * b1
    b = np.where(sw > 0, np.where(both, lin, np.maximum(b0, b1)), b0)
    return np.where(son, b - t_next, -np.inf)


def forward_pass(
    model: StageModel,
    axes: GridAxes,
    cost_to_go: np.ndarray,
    tie_rtol: float = 4e-7,
    t_viable: np.ndarray | None = None,
    max_backtracks: int | None = None,
) -> dict[str, Any]:
    """Re-minimize at the continuous state against the stored cost-to-go, stage by stage.

    The cost-to-go only penalizes T_gen softly past each SOC row's feasible range, so the
    greedy choice can walk into a state from which every control breaks a constraint (a
    dead end: the generator at T_gen,max under a demand the battery cannot take over).
    With ``t_viable`` (the backward pass's viable T_gen bound per stage and SOC row) the
    controls whose next state stays within the bound are ranked first, each group by
    c_k·dt + J_{k+1}; the rest follow, least violation first. A dead end met anyway (the
    bound over-approximates the viable set) is undone by bounded backtracking: the bound
    of the dead-end stage is lowered below the failed temperature at its SOC cell (by a
    step that doubles with every failure there) and the previous stage takes its best
    untried control under the lowered bound. ``max_backtracks`` (default 2·n_stages)
    bounds the stages undone; the first dead end is reported when it runs out.
    """
    n, dt = model.n_stages, model.dt_s
    soc_ax, t_ax, u = axes.soc, axes.temp_c, axes.p_batt_w
    ds, dtc = soc_ax[1] - soc_ax[0], t_ax[1] - t_ax[0]
    j_init = initial_cost_to_go(model, axes, cost_to_go[0])
    if not j_init < INFEASIBLE:
        raise InfeasibleProblemError(
            f"infeasible problem: the initial state (SOC {model.soc_initial}, T_gen "
            f"{model.t_gen_initial_c} °C) has no feasible path to the terminal window on this "
            "grid (stage 0)",
            0,
            Reason.SOC_FINAL.name,
        )
    budget = 2 * n if max_backtracks is None else int(max_backtracks)
    tv = None if t_viable is None else t_viable.copy()  # lowered where dead ends are met
    soc = np.empty(n + 1)
    temp = np.empty(n + 1)
    ctrl = np.empty(n, np.int64)
    cost = np.empty(n)
    soc[0], temp[0] = model.soc_initial, model.t_gen_initial_c
    # per stage, for the current state: (v, next SOC, next T, stage cost, tried mask)
    stages: list[tuple[np.ndarray, ...] | None] = [None] * n
    fails = np.zeros(n + 1, np.int64)
    strict = np.zeros(n, bool)
    first_error: InfeasibleProblemError | None = None
    backtracks = 0
    k = 0
    while k < n:
        if stages[k] is None:
            s_side = model.soc_side(np.full(u.size, soc[k]), u)
            t_side = model.temp_side(k, np.full(u.size, temp[k]), u)
            si, sw, son = axis_index_weight(s_side.soc_next, soc_ax[0], ds, soc_ax.size)
            ti, tw, ton = axis_index_weight(t_side.t_next_c, t_ax[0], dtc, t_ax.size)
            ok = (s_side.reason == Reason.OK) & (t_side.reason == Reason.OK) & son & ton
            inside = None
            if k == n - 1:
                inside = (s_side.soc_next >= model.soc_final_min) & (
                    s_side.soc_next <= model.soc_final_max
                )
                ok &= inside
            v = np.full(u.size, np.inf)
            jn = interp_cost_to_go(cost_to_go[k + 1], si[ok], sw[ok], ti[ok], tw[ok])
            v[ok] = t_side.cost[ok] * dt + jn
            v[v >= INFEASIBLE] = np.inf
            if not np.isfinite(v).any() and first_error is None:
                first_error = dead_end_error(model, k, soc[k], temp[k], u, soc_ax,
                                             s_side, t_side, son, ton, inside)  # fmt: skip
            stages[k] = (
                v,
                np.asarray(s_side.soc_next, np.float64),
                np.asarray(t_side.t_next_c, np.float64),
                np.asarray(t_side.cost, np.float64) * dt,
                ~np.isfinite(v),  # tried (or infeasible)
            )
        entry = stages[k]
        assert entry is not None  # filled above
        v, s_next, t_next, c_k, tried = entry
        free = ~tried
        if not free.any():
            # a dead end: undo the previous stage and steer it below this state
            if k == 0 or backtracks >= budget:
                assert first_error is not None
                if Reason.T_GEN_HIGH.name not in first_error.binding:
                    raise coarse_grid_error(first_error, ds, backtracks)
                if backtracks:
                    hint = ""
                    if {Reason.T_GEN_HIGH.name, Reason.SOC_FINAL.name} <= first_error.binding:
                        hint = (
                            "; no path found keeps T_gen at or below its limit and returns "
                            "the SOC to the terminal window on this objective's operating "
                            "line (lower the load, widen the window or raise T_gen,max)"
                        )
                    first_error.args = (
                        f"infeasible problem: {first_error} (not avoided by {backtracks} stages of "
                        f"backtracking){hint}",
                    )
                raise first_error
            if tv is not None:
                fails[k] += 1
                step = 1e-3 * dtc * 2.0 ** min(fails[k] - 1, 30)
                i = int(np.clip(np.floor((soc[k] - soc_ax[0]) / ds), 0, soc_ax.size - 1))
                rows = slice(i, min(i + 2, soc_ax.size))
                tv[k, rows] = np.minimum(tv[k, rows], temp[k] - step)
            stages[k] = None
            strict[k] = False
            backtracks += 1
            k -= 1
            strict[k] = tv is not None
            continue
        if tv is not None:
            margin = viable_next(tv[k + 1], soc_ax, s_next, t_next)
            inside_bound = free & (margin >= VIABLE_MARGIN * dtc)
        else:
            margin = np.zeros(u.size)
            inside_bound = free
        if not inside_bound.any() and strict[k]:
            # backtracked into: only a control within the (lowered) bound may follow
            tried[:] = True
            continue
        if inside_bound.any():
            vv = np.where(inside_bound, v, np.inf)
            vmin = float(np.min(vv))
            tol = tie_rtol * (abs(vmin) + 1e-30)
            best = int(np.flatnonzero(vv <= vmin + tol)[0])
        else:
            # nothing stays within the bound: the least violation first, then the cost
            mm = np.where(free, margin, -np.inf)
            top = np.flatnonzero(mm >= float(np.max(mm)) - 1e-9)
            best = int(top[np.argmin(v[top])])
        tried[best] = True
        ctrl[k] = best
        cost[k] = float(c_k[best])
        soc[k + 1] = float(s_next[best])
        temp[k + 1] = float(t_next[best])
        k += 1
    return {
        "p_batt_w": u[ctrl].copy(),
        "control_index": ctrl,
        "soc": soc,
        "t_gen_c": temp,
        "stage_cost": cost,
        "optimal_cost_grid": j_init,
        "forward_cost": float(cost.sum()),
        "backtracks": backtracks,
    }
