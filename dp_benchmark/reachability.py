"""Reachability pruning: the box of grid states worth solving at every stage.

Forward bounds: the SOC rows and T_gen columns reachable from the initial state (SOC_0,
T_0), propagated stage by stage over every control feasible somewhere in the box.
Backward bounds: the SOC rows from which the terminal window stays reachable. The
backward pass solves the intersection; rows reachable from SOC_0 but outside the backward
bounds carry the terminal penalty's linear extension. Where the bounds already show the
problem infeasible, :func:`reachable_box` raises
:class:`~dp_benchmark.diagnostics.InfeasibleProblemError` naming the stage and the
binding constraint.
"""

from __future__ import annotations

import numpy as np

from dp_benchmark.diagnostics import InfeasibleProblemError, describe_reasons, stage_text
from dp_benchmark.grid import GridAxes
from dp_benchmark.problem import StageModel
from dp_benchmark.tables import SocTables, terminal_soc_tables
from exms_gym.reasons import Reason, reason_name

__all__ = ["reachable_box"]

_CODES = frozenset(int(c) for c in Reason)


def reachable_box(
    model: StageModel, axes: GridAxes, st: SocTables, margin: int = 2
) -> tuple[np.ndarray, float]:
    """Bounds of the states worth solving, per stage, and an upper bound of the total cost
    along any feasible path (for the terminal penalty).

    Columns: SOC rows [lo, hi) reachable from SOC_0 and able to reach the terminal window
    (solved by the kernel), T_gen columns [lo, hi) reachable from T_0, and SOC rows [lo, hi)
    reachable from SOC_0 (rows of these outside the first range get the terminal
    penalty's linear extension of the nearest solved row).

    The backward bounds keep ``margin`` extra SOC rows, so that a state near their edge
    does not interpolate against a pruned row."""
    soc, temp, u = axes.soc, axes.temp_c, axes.p_batt_w
    n, n_s, n_t = model.n_stages, soc.size, temp.size
    ds, dt_c = soc[1] - soc[0], temp[1] - temp[0]
    box = np.zeros((n + 1, 6), np.int64)
    f0 = (model.soc_initial - soc[0]) / ds
    t0 = (model.t_gen_initial_c - temp[0]) / dt_c
    if not (-1e-9 <= f0 <= n_s - 1 + 1e-9):
        raise InfeasibleProblemError(
            f"initial SOC {model.soc_initial} lies outside the SOC grid [{soc[0]}, {soc[-1]}]",
            0,
            (Reason.SOC_LOW if f0 < 0 else Reason.SOC_HIGH).name,
        )
    a = int(np.clip(np.floor(f0 + 1e-9), 0, n_s - 1))
    b = int(np.clip(np.ceil(f0 - 1e-9), 0, n_s - 1))
    tl = th = model.t_gen_initial_c
    box[0, :4] = (a, b + 1, int(np.floor(t0 + 1e-9)), min(int(np.ceil(t0 - 1e-9)), n_t - 1) + 1)
    rng = np.arange(n_s)
    cost_bound = 0.0
    for k in range(n):
        side = model.temp_side(k, np.array([[tl], [th]]), u[None, :])
        r_t = np.where(side.reason[0] == Reason.OK, Reason.OK, side.reason[1]).astype(np.int8)
        ok_t = r_t == Reason.OK
        rows = slice(a, b + 1)
        lo = np.maximum(st.u_lo[rows], 0)
        hi = st.u_hi[rows]
        ok_s = np.zeros(u.size, bool)
        has_row = hi > lo
        if has_row.any():
            ok_s[int(lo[has_row].min()) : int(hi[has_row].max())] = True
        ok = ok_t & ok_s
        if not ok.any():
            r_s = st.reason[a] if not ok_s.any() else np.zeros(u.size, np.int8)
            reasons = np.where(
                ok_t, np.where(ok_s, Reason.OK, np.maximum(r_s, Reason.CELL_CURRENT)), r_t
            )
            top, text = describe_reasons(reasons, u)
            raise InfeasibleProblemError(
                f"infeasible problem: no feasible control at {stage_text(model, k)} from "
                f"SOC in [{soc[a]:.4f}, {soc[b]:.4f}], T_gen in [{tl:.1f}, {th:.1f}] °C; "
                f"binding: {text}",
                k,
                top,
            )
        u_ok = np.flatnonzero(ok)
        uf, ul = int(u_ok[0]), int(u_ok[-1]) + 1
        lo_k = np.maximum(lo, uf)
        hi_k = np.minimum(hi, ul)
        live = hi_k > lo_k
        r_live = rng[rows][live]
        if r_live.size == 0:
            raise InfeasibleProblemError(
                f"infeasible problem: no feasible control at {stage_text(model, k)} from the "
                f"reachable SOC [{soc[a]:.4f}, {soc[b]:.4f}] (battery side)",
                k,
                reason_name(np.max(st.reason[a])),
            )
        lo_l, hi_l = lo_k[live], hi_k[live]
        low = st.s_idx[r_live, hi_l - 1]
        up = st.s_idx[r_live, lo_l] + (st.s_w[r_live, lo_l] > 0)
        a, b = int(low.min()), int(min(up.max(), n_s - 1))
        cost_bound += model.dt_s * float(np.max(np.abs(side.cost[:, ok])))
        tl = max(float(np.min(side.t_next_c[0][ok])), temp[0])
        th = min(float(np.max(side.t_next_c[1][ok])), temp[-1])
        box[k + 1, :4] = (
            a,
            b + 1,
            max(int(np.floor((tl - temp[0]) / dt_c + 1e-9)), 0),
            min(int(np.ceil((th - temp[0]) / dt_c - 1e-9)), n_t - 1) + 1,
        )
        # propagate the grid points of the box, not the continuous bounds, so that every
        # grid state in the box has its successors inside the next box
        tl, th = temp[box[k + 1, 2]], temp[box[k + 1, 3] - 1]
    # backward bounds on SOC: rows from which the terminal window stays reachable
    rng_all = np.arange(n_s)
    last = terminal_soc_tables(st, model)
    c, d = 0, n_s - 1
    lo_all, hi_all = st.u_lo, st.u_hi
    has = hi_all > lo_all
    safe_hi = np.maximum(hi_all - 1, 0)
    low_next = st.s_idx[rng_all, safe_hi]
    up_next = st.s_idx[rng_all, lo_all] + (st.s_w[rng_all, lo_all] > 0)
    for k in range(n, -1, -1):
        if k < n:
            if k == n - 1:
                reach = last.u_hi > last.u_lo
            else:
                reach = has & (up_next >= c) & (low_next <= d)
            if reach.any():
                first, final = np.flatnonzero(reach)[[0, -1]]
                reach[max(first - margin, 0) : min(final + margin, n_s - 1) + 1] = True
            if not reach.any():
                raise InfeasibleProblemError(
                    f"infeasible problem: no state at {stage_text(model, k)} can reach the "
                    "terminal window",
                    k,
                    Reason.SOC_FINAL.name,
                )
            reach_rows = np.flatnonzero(reach)
            c, d = int(reach_rows[0]), int(reach_rows[-1])
        s_lo, s_hi = max(box[k, 0], c), min(box[k, 1], d + 1)
        if s_lo >= s_hi:
            fa, fb = box[k, 0], box[k, 1] - 1
            need = (
                "charge"
                if (fb < c or (k == n and soc[fb] < model.soc_final_min))
                else ("discharge")
            )
            u_ext = 0 if need == "charge" else u.size - 1
            kk = min(k, n - 1)
            side = model.temp_side(kk, np.array([model.t_gen_initial_c]), u[u_ext : u_ext + 1])
            r = int(side.reason[0]) or int(st.reason[fb if need == "charge" else fa, u_ext])
            if not r:
                reason = Reason.CELL_CURRENT.name
            elif r in _CODES:
                reason = reason_name(r)
            else:
                reason = Reason.SOC_FINAL.name
            raise InfeasibleProblemError(
                f"infeasible problem: at {stage_text(model, kk)} the SOC reachable from "
                f"SOC_0 is [{soc[fa]:.4f}, {soc[fb]:.4f}] but reaching the terminal window "
                f"[{model.soc_final_min:.4f}, {model.soc_final_max:.4f}] needs "
                f"[{soc[c]:.4f}, {soc[d]:.4f}]: the battery cannot {need} fast enough "
                f"(binding: {reason} at the extreme control)",
                kk,
                reason,
            )
        box[k, 4], box[k, 5] = box[k, 0], box[k, 1]
        box[k, 0], box[k, 1] = s_lo, s_hi
    return box, cost_bound
