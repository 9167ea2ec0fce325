"""Dynamic Programming over (SOC, T_gen) with control P_batt: backward and forward passes.

Backward pass (Bellman): J_N = 0 on the terminal window of SOC, big-M elsewhere;
J_k(x) = min_u c_k(x, u)·dt + J_{k+1}(f_k(x, u)), J_{k+1} interpolated bilinearly on the
grid (:mod:`dp_benchmark.kernels`). Reachability pruning restricts every stage to the box
of grid states that are both reachable from (SOC_0, T_0) (forward bounds) and able to
reach the terminal window (backward bounds on SOC). The cost-to-go of every stage is kept
in float32 and the policy as uint16 control indices.

Forward pass: from the continuous initial state, at every stage every control is
evaluated at the actual state and the one minimizing c_k·dt + J_{k+1} (interpolated) is
applied; the state follows the model's continuous dynamics, not the grid. The backward
pass also keeps, per stage and SOC row, the highest T_gen from which the rest of the
mission can be run without breaking a T-side constraint (the viable bound); the forward
pass prefers controls whose next state stays below it and backtracks (bounded) when it
meets a dead end anyway (:func:`forward_pass`).

An infeasible problem is refused with :class:`InfeasibleProblemError`, naming the stage
and the binding constraint: before the backward pass where the forward bounds show it
(no feasible control from any reachable state, or the terminal window out of reach),
otherwise at the first stage (from the end) where no grid state is feasible.
"""

from __future__ import annotations

import time
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numba
import numpy as np

from dp_benchmark.grid import DPGrid, GridAxes, make_axes
from dp_benchmark.kernels import (
    BIG,
    INFEASIBLE,
    axis_index_weight,
    interp_cost_to_go,
    pad_cost_to_go,
    padded_width,
    stage_kernel,
    stage_kernel_stencil,
    stage_numpy,
    stencil_coefficients,
    viable_temp_kernel,
)
from dp_benchmark.problem import REASON_NAMES, StageModel

# Slope of the T_gen penalty past the feasible T range, as the fraction of the cost bound
# that one T cell costs. Bilinear interpolation with sub-cell moves smears the penalty's
# kink over a few cells (upwind numerical diffusion), so a steep slope would leak into
# states that never come near the limit; the forward pass enforces the limit exactly.
T_PENALTY_FACTOR = 0.01
# Stages' worth of the most expensive running cost that missing the terminal window by its
# tolerance costs (the terminal penalty's slope, see solve()).
TERMINAL_STAGES = 10.0
# The forward pass keeps this fraction of a T cell below the viable T_gen bound: the bound
# is exact only up to its interpolation (linear in T' between grid temperatures and in SOC
# between rows), errors of a few thousandths of a kelvin that add up while a trajectory
# rides it; 0.02 K on the quick grid costs nothing measurable.
VIABLE_MARGIN = 0.01
ROW_BLOCK = 8  # SOC rows per block of the stencil kernel
# Below this many evaluations per stage the kernel runs on one thread (a thread team's
# start-up and barrier cost more than they save, worst on a busy machine); the next
# stage's tables are built on another thread meanwhile.
PARALLEL_MIN_EVALUATIONS = 30_000_000


class InfeasibleProblemError(ValueError):
    """The DP problem has no feasible solution; ``stage`` and ``reason`` say where and why,
    ``binding`` every constraint that binds there (``{reason}`` unless given)."""

    def __init__(
        self, message: str, stage: int, reason: str, binding: frozenset[str] | None = None
    ) -> None:
        super().__init__(message)
        self.stage = stage
        self.reason = reason
        self.binding = frozenset({reason}) if binding is None else binding


@dataclass
class SocTables:
    """Stage-independent SOC side over (SOC grid, control grid)."""

    s_idx: np.ndarray  # int32 [n_soc, n_u]; n_soc (a big-M padding row) where infeasible
    s_w: np.ndarray  # float32 [n_soc, n_u]
    s_next: np.ndarray  # float64 [n_soc, n_u]
    reason: np.ndarray  # int8 [n_soc, n_u]; off-grid next SOC counts as SOC_LOW/SOC_HIGH
    u_lo: np.ndarray  # int32 [n_soc], first feasible control
    u_hi: np.ndarray  # int32 [n_soc], one past the last feasible control


@dataclass
class TempTables:
    """Stage-dependent T side over (control grid, T grid), transposed for the kernel."""

    t_idx: np.ndarray  # int32 [n_u, n_temp]
    t_w: np.ndarray  # float32 [n_u, n_temp]
    t_cost: np.ndarray  # float32 [n_u, n_temp], cost·dt or big-M
    reason: np.ndarray  # int8 [n_u, n_temp]
    u_first: int
    u_last: int  # one past
    # float64 [n_u, n_temp], T' at the grid temperatures; +inf where the control is
    # infeasible there for a reason other than T_gen,max (for the viable T_gen bound)
    t_next_c: np.ndarray | None = None


@dataclass
class DPSolution:
    """Everything a solve produces; the trajectory is the forward pass at continuous state."""

    axes: GridAxes
    cost_to_go: np.ndarray  # float32 [n_stages + 1, n_soc + 2, n_temp] (2 padding rows)
    policy: np.ndarray | None  # uint16 [n_stages, n_soc, n_temp]
    box: np.ndarray  # int64 [n_stages + 1, 4]: soc rows [lo, hi), temp cols [lo, hi)
    p_batt_w: np.ndarray  # [n_stages] chosen controls
    control_index: np.ndarray  # [n_stages]
    soc: np.ndarray  # [n_stages + 1]
    t_gen_c: np.ndarray  # [n_stages + 1]
    stage_cost: np.ndarray  # [n_stages], running cost · dt along the forward pass
    optimal_cost_grid: float  # J_0 interpolated at the initial state
    forward_cost: float  # sum of stage costs of the forward pass
    backward_time_s: float
    forward_time_s: float
    evaluations: int
    storage_bytes: int
    kernel: str
    timings: dict[str, float] = field(default_factory=dict)
    # float64 [n_stages + 1, n_soc + 1]: the viable T_gen bound per stage and SOC row (a −inf
    # padding row last); see :func:`viable_temp_bound`
    t_viable_c: np.ndarray | None = None
    backtracks: int = 0  # stages the forward pass undid after meeting a dead end

    @property
    def solve_time_s(self) -> float:
        return self.backward_time_s + self.forward_time_s + self.timings.get("setup_s", 0.0)

    @property
    def evaluations_per_s(self) -> float:
        return self.evaluations / max(self.backward_time_s, 1e-12)


# --- tables --------------------------------------------------------------------------------
def soc_tables(model: StageModel, axes: GridAxes) -> SocTables:
    soc, u = axes.soc, axes.p_batt_w
    side = model.soc_side(soc[:, None], u[None, :])
    n_s = soc.size
    d = soc[1] - soc[0]
    idx, w, on = axis_index_weight(side.soc_next, soc[0], d, n_s)
    reason = np.asarray(side.reason, np.int8).copy()
    below = side.soc_next < soc[0]
    reason[(reason == 0) & ~on & below] = 3
    reason[(reason == 0) & ~on & ~below] = 4
    ok = reason == 0
    idx = np.where(ok, idx, n_s).astype(np.int32)
    w = np.where(ok, w, 0.0).astype(np.float32)
    any_ok = ok.any(axis=1)
    lo = np.where(any_ok, ok.argmax(axis=1), 0).astype(np.int32)
    hi = np.where(any_ok, u.size - ok[:, ::-1].argmax(axis=1), 0).astype(np.int32)
    return SocTables(idx, w, np.asarray(side.soc_next, float), reason, lo, hi)


def terminal_soc_tables(st: SocTables, model: StageModel) -> SocTables:
    """SOC side of the last stage: the terminal window is checked exactly on the continuous
    next SOC (J_N = 0 inside, big-M outside), not through grid interpolation."""
    inside = (st.s_next >= model.soc_final_min) & (st.s_next <= model.soc_final_max)
    ok = (st.reason == 0) & inside
    n_s, n_u = st.s_idx.shape
    reason = np.where((st.reason == 0) & ~inside, np.int8(9), st.reason).astype(np.int8)
    any_ok = ok.any(axis=1)
    lo = np.where(any_ok, ok.argmax(axis=1), 0).astype(np.int32)
    hi = np.where(any_ok, n_u - ok[:, ::-1].argmax(axis=1), 0).astype(np.int32)
    return SocTables(
        np.where(ok, st.s_idx, n_s).astype(np.int32),
        np.where(ok, st.s_w, 0.0).astype(np.float32),
        st.s_next,
        reason,
        lo,
        hi,
    )


def temp_tables(model: StageModel, axes: GridAxes, k: int, dt_s: float) -> TempTables:
    t, u = axes.temp_c, axes.p_batt_w
    side = model.temp_side(k, t[None, :], u[:, None])  # [n_u, n_temp]
    n_t = t.size
    idx, w, on = axis_index_weight(side.t_next_c, t[0], t[1] - t[0], n_t)
    reason = np.asarray(side.reason, np.int8).copy()
    t_next = np.where((reason == 0) | (reason == 8), np.asarray(side.t_next_c, np.float64), np.inf)
    reason[(reason == 0) & ~on & (side.t_next_c > t[-1])] = 8
    # grid states above T_gen,max (the axis ends at the first point at or past it) are
    # infeasible; they only carry the linear extension that interpolation next to it reads
    reason[(reason == 0) & (t[None, :] > model.t_gen_max_c + 1e-9)] = 8
    ok = (reason == 0) & on
    cost = np.asarray(side.cost, np.float64) * dt_s
    if not np.isfinite(cost[ok]).all():
        raise ValueError(f"stage {k}: the model returned a non-finite running cost")
    t_cost = np.where(ok, cost, BIG).astype(np.float32)
    any_u = ok.any(axis=1)
    first = int(any_u.argmax()) if any_u.any() else 0
    last = int(u.size - any_u[::-1].argmax()) if any_u.any() else 0
    return TempTables(
        np.where(ok, idx, 0).astype(np.int32),
        np.where(ok, w, 0.0).astype(np.float32),
        t_cost,
        reason,
        first,
        last,
        t_next,
    )


# --- infeasibility reports -------------------------------------------------------------------
def _describe(reasons: np.ndarray, u: np.ndarray) -> tuple[str, str]:
    """The most frequent binding constraint and the P_batt ranges where each one binds."""
    counts = Counter(int(r) for r in reasons if r != 0)
    if not counts:
        return "OK", "no binding constraint"
    top = REASON_NAMES[counts.most_common(1)[0][0]]
    parts = []
    for code, _ in counts.most_common():
        sel = u[reasons == code]
        parts.append(
            f"{REASON_NAMES[code]} for P_batt in [{sel.min() / 1e3:.1f}, {sel.max() / 1e3:.1f}] kW"
        )
    return top, "; ".join(parts)


def _box_binding(
    st: SocTables, tt: TempTables, rows: slice, cols: slice, mask: np.ndarray
) -> tuple[Counter, dict[int, np.ndarray]]:
    """Over the (state, control) pairs of the masked states [rows × cols]: how often each
    constraint binds at once (SOC side first, then T side) and for which controls; code
    -1 counts the pairs that are feasible now but lead to an infeasible next state."""
    s = st.reason[rows]  # [R, U]
    t = tt.reason[:, cols]  # [U, C]
    m = mask.astype(np.float64)
    # pairs with a feasible SOC side, per (control, T column)
    free = (s == 0).T.astype(np.float64) @ m  # [U, C]
    per_row = m.sum(axis=1)  # masked columns per row
    counts: Counter = Counter()
    controls: dict[int, np.ndarray] = {}
    for code in np.unique(s[s != 0]):
        hit = (s == code) * per_row[:, None]
        if hit.sum() > 0:
            counts[int(code)] = int(hit.sum())
            controls[int(code)] = hit.sum(axis=0) > 0
    for code in np.unique(t):
        hit = free * (t == code)
        if hit.sum() > 0:
            key = -1 if code == 0 else int(code)
            counts[key] += int(hit.sum())
            controls[key] = controls.get(key, np.zeros(t.shape[0], bool)) | (hit.sum(axis=1) > 0)
    return counts, controls


def _empty_box_error(
    model: StageModel,
    axes: GridAxes,
    st: SocTables,
    tt: TempTables,
    cost_to_go: np.ndarray,
    box: np.ndarray,
    k: int,
    look_ahead: int = 200,
) -> InfeasibleProblemError:
    """The error for a stage whose whole box is infeasible, naming the binding constraint.

    Constraints that bind at stage k itself are named with their P_batt ranges. Controls
    that are feasible at stage k but only lead to infeasible states of stage k + 1 are
    traced forward: the constraint named for them is the one that binds at the infeasible
    states of the first later stage where one binds at once."""
    u = axes.p_batt_w
    n_s = axes.soc.size
    i0, i1, j0, j1 = (int(v) for v in box[k, :4])
    counts, controls = _box_binding(
        st, tt, slice(i0, i1), slice(j0, j1), np.ones((i1 - i0, j1 - j0), bool)
    )
    parts = [
        f"{REASON_NAMES[c]} for P_batt in [{u[controls[c]].min() / 1e3:.1f}, "
        f"{u[controls[c]].max() / 1e3:.1f}] kW"
        for c, _ in counts.most_common()
        if c != -1
    ]
    now = Counter({c: v for c, v in counts.items() if c != -1})
    top = REASON_NAMES[now.most_common(1)[0][0]] if now else None
    if -1 in counts:
        later, at = None, None
        for kk in range(k + 1, min(k + 1 + look_ahead, model.n_stages)):
            a, b, c, d = (int(v) for v in box[kk, :4])
            bad = ~(cost_to_go[kk, a:b, c:d] < INFEASIBLE)
            if not bad.any():
                continue
            tk = temp_tables(model, axes, kk, model.dt_s)
            ck, _ = _box_binding(st, tk, slice(a, min(b, n_s)), slice(c, d), bad)
            ck.pop(-1, None)
            if ck:
                later, at = REASON_NAMES[ck.most_common(1)[0][0]], kk
                break
        if later is None:
            later, at = "SOC_FINAL", model.n_stages
        sel = u[controls[-1]]
        parts.append(
            f"P_batt in [{sel.min() / 1e3:.1f}, {sel.max() / 1e3:.1f}] kW is feasible now but "
            f"leads only to infeasible states, where {later} binds from stage {at} on"
        )
        if top is None or counts[-1] >= now.most_common(1)[0][1]:
            top = later
    return InfeasibleProblemError(
        f"infeasible problem: no grid state in the reachable box at {_stage_text(model, k)} "
        f"(SOC [{axes.soc[i0]:.4f}, {axes.soc[i1 - 1]:.4f}], T_gen [{axes.temp_c[j0]:.1f}, "
        f"{axes.temp_c[j1 - 1]:.1f}] °C) can reach the end feasibly; binding: " + "; ".join(parts),
        k,
        top,
    )


def _stage_text(model: StageModel, k: int) -> str:
    return f"stage {k} (t = {k * model.dt_s:g} s, P_req = {model.p_req_w[k] / 1e3:.1f} kW)"


# --- reachability ----------------------------------------------------------------------------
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
            "SOC_LOW" if f0 < 0 else "SOC_HIGH",
        )
    a = int(np.clip(np.floor(f0 + 1e-9), 0, n_s - 1))
    b = int(np.clip(np.ceil(f0 - 1e-9), 0, n_s - 1))
    tl = th = model.t_gen_initial_c
    box[0, :4] = (a, b + 1, int(np.floor(t0 + 1e-9)), min(int(np.ceil(t0 - 1e-9)), n_t - 1) + 1)
    rng = np.arange(n_s)
    cost_bound = 0.0
    for k in range(n):
        side = model.temp_side(k, np.array([[tl], [th]]), u[None, :])
        r_t = np.where(side.reason[0] == 0, 0, side.reason[1]).astype(np.int8)
        ok_t = r_t == 0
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
            reasons = np.where(ok_t, np.where(ok_s, 0, np.maximum(r_s, 1)), r_t)
            top, text = _describe(reasons, u)
            raise InfeasibleProblemError(
                f"infeasible problem: no feasible control at {_stage_text(model, k)} from "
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
                f"infeasible problem: no feasible control at {_stage_text(model, k)} from the "
                f"reachable SOC [{soc[a]:.4f}, {soc[b]:.4f}] (battery side)",
                k,
                REASON_NAMES[int(np.max(st.reason[a]))],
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
                    f"infeasible problem: no state at {_stage_text(model, k)} can reach the "
                    "terminal window",
                    k,
                    "SOC_FINAL",
                )
            rows = np.flatnonzero(reach)
            c, d = int(rows[0]), int(rows[-1])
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
            reason = REASON_NAMES.get(r, "SOC_FINAL") if r else "CELL_CURRENT"
            raise InfeasibleProblemError(
                f"infeasible problem: at {_stage_text(model, kk)} the SOC reachable from "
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


# --- passes ----------------------------------------------------------------------------------
def _progress(enabled: bool, total: int):
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    return Progress(
        TextColumn("[bold]DP backward"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[rate]} stages/s"),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        disable=not enabled,
        transient=False,
    )


def solve(
    model: StageModel,
    grid: DPGrid | GridAxes,
    *,
    progress: bool = False,
    store_policy: bool = True,
    kernel: str = "numba",
    tie_rtol: float = 4e-7,
) -> DPSolution:
    """Solve the DP problem of ``model`` on ``grid``.

    Args:
        model: the stage model (:class:`~dp_benchmark.problem.PowertrainStageModel` or
            :class:`~dp_benchmark.problem.TableStageModel`).
        grid: a :class:`DPGrid` (bounds resolved against the model) or ready axes.
        progress: show a progress bar with stages per second and the time left.
        store_policy: keep the uint16 policy of every stage (not needed by the forward
            pass, which re-minimizes; ``False`` saves 2 bytes per state and stage).
        kernel: ``"numba"`` (fused parallel kernel) or ``"numpy"`` (plain vectorized).
        tie_rtol: ties within this fraction of the cost-to-go scale go to the lowest
            control index.
    """
    t_setup = time.perf_counter()
    axes = grid if isinstance(grid, GridAxes) else make_axes(grid, model)
    n, dt = model.n_stages, model.dt_s
    n_s, n_t, n_u = axes.shape
    if n_u > np.iinfo(np.uint16).max:
        raise ValueError(f"{n_u} controls do not fit the uint16 policy; coarsen d_p_batt_w")
    st = soc_tables(model, axes)
    box, cost_bound = reachable_box(model, axes, st)
    tol = max(0.5 * (model.soc_final_max - model.soc_final_min), axes.soc[1] - axes.soc[0])
    # Missing the SOC window by its tolerance costs as much as the TERMINAL_STAGES most
    # expensive stages: far more than that much charge is worth, yet a slope of the order of
    # the cost-to-go's own, so that bilinear interpolation does not smear a cliff into the
    # interior (a slope of ten whole-mission costs per tolerance biased the cost-to-go by
    # 10-20 % and made the optimum lose to a charge-sustaining ECMS by about 5 %).
    slope = terminal_slope(cost_bound / max(n, 1), tol, TERMINAL_STAGES)
    slope_t = terminal_slope(cost_bound, axes.temp_c[1] - axes.temp_c[0], T_PENALTY_FACTOR)
    setup_s = time.perf_counter() - t_setup

    cost_to_go = np.full((n + 1, n_s + 2, n_t), BIG, np.float32)
    policy = np.zeros((n, n_s, n_t), np.uint16) if store_policy else None
    scratch_pol = None if store_policy else np.zeros((n_s, n_t), np.uint16)
    cost_to_go[n, :n_s] = terminal_cost(axes.soc, model, slope)[:, None]
    stage_fn = stage_kernel if kernel == "numba" else stage_numpy
    n_tp = padded_width(n_t)
    jp = np.zeros((n_s + 2, n_tp), np.float32)  # padded copy of J_{k+1} for the stencil kernel
    evaluations = 0
    t0 = time.perf_counter()
    t_side_s = 0.0
    per_stage = int(np.maximum(st.u_hi - st.u_lo, 0).sum()) * n_t
    threads = 1 if per_stage < PARALLEL_MIN_EVALUATIONS else numba.get_num_threads()

    def tables(k: int) -> tuple[TempTables, np.ndarray | None, float]:
        ts = time.perf_counter()
        tt = temp_tables(model, axes, k, dt)
        coef = (
            stencil_coefficients(tt.t_idx, tt.t_w, tt.t_cost, n_tp) if kernel == "numba" else None
        )
        return tt, coef, time.perf_counter() - ts

    scale_next = _abs_max_finite(cost_to_go[n])
    t_viable = np.full((n + 1, n_s + 1), -np.inf)
    t_viable[n, :n_s] = model.t_gen_max_c
    pool = ThreadPoolExecutor(max_workers=1)
    with _progress(progress, n) as bar, pool, _numba_threads(threads):
        task = bar.add_task("backward", total=n, rate="-")
        ahead = pool.submit(tables, n - 1)
        for k in range(n - 1, -1, -1):
            tt, coef, t_tab = ahead.result()
            t_side_s += t_tab
            if k > 0:
                ahead = pool.submit(tables, k - 1)  # built while this stage's kernel runs
            i0, i1, j0, j1, f0, f1 = (int(v) for v in box[k])
            j_next = cost_to_go[k + 1]
            scale = scale_next
            scale += float(np.max(np.abs(tt.t_cost[tt.t_cost < INFEASIBLE]), initial=0.0))
            tie_tol = np.float32(tie_rtol * scale)
            sk = st
            u_lo = np.maximum(sk.u_lo, tt.u_first).astype(np.int32)
            u_hi = np.minimum(sk.u_hi, tt.u_last).astype(np.int32)
            u_hi = np.maximum(u_hi, u_lo)
            pol = policy[k] if policy is not None else scratch_pol
            # the viable T_gen bound of this stage, for the forward pass
            viable_temp_kernel(
                t_viable[k + 1], sk.s_idx, sk.s_w, u_lo, u_hi, tt.t_next_c, axes.temp_c,
                model.t_gen_max_c, 0, n_s, t_viable[k],
            )  # fmt: skip
            if coef is not None:
                pad_cost_to_go(j_next, jp)
                ev = stage_kernel_stencil(
                    j_next, sk.s_idx, sk.s_w, u_lo, u_hi, coef, i0, i1, j0, j1, tie_tol,
                    ROW_BLOCK, cost_to_go[k], pol, jp,
                )  # fmt: skip
            else:
                ev = stage_fn(
                    j_next, sk.s_idx, sk.s_w, u_lo, u_hi, tt.t_idx, tt.t_w, tt.t_cost,
                    i0, i1, j0, j1, tie_tol, cost_to_go[k], pol,
                )  # fmt: skip
            evaluations += int(ev)
            if not (cost_to_go[k, i0:i1, j0:j1] < INFEASIBLE).any():
                raise _empty_box_error(model, axes, st, tt, cost_to_go, box, k)
            _extend_rows(cost_to_go[k], axes.soc, i0, i1, j0, j1, f0, f1, slope)
            # the tie tolerance scales with the solved cost-to-go, not with the T penalty
            scale_next = _abs_max_finite(cost_to_go[k])
            _extend_temp(cost_to_go[k], axes.temp_c, min(f0, i0), max(f1, i1), slope_t)
            done = n - k
            el = time.perf_counter() - t0
            bar.update(task, advance=1, rate=f"{done / max(el, 1e-9):.1f}")
    backward_s = time.perf_counter() - t0

    tf = time.perf_counter()
    fwd = forward_pass(model, axes, cost_to_go, tie_rtol, t_viable)
    forward_s = time.perf_counter() - tf
    storage = cost_to_go.nbytes + t_viable.nbytes + (policy.nbytes if policy is not None else 0)
    return DPSolution(
        axes=axes,
        cost_to_go=cost_to_go,
        policy=policy,
        box=box,
        backward_time_s=backward_s,
        forward_time_s=forward_s,
        evaluations=evaluations,
        storage_bytes=int(storage),
        kernel=kernel,
        timings={"setup_s": setup_s, "temp_side_s": t_side_s},
        t_viable_c=t_viable,
        **fwd,
    )


@contextmanager
def _numba_threads(n: int):
    """Run the numba parallel regions of this thread on ``n`` threads, then restore."""
    before = numba.get_num_threads()
    numba.set_num_threads(n)
    try:
        yield
    finally:
        numba.set_num_threads(before)


def _abs_max_finite(j: np.ndarray) -> float:
    finite = j[j < INFEASIBLE]
    return float(np.max(np.abs(finite))) if finite.size else 0.0


def _extend_temp(j, temp, i0, i1, slope) -> None:
    """Fill the big-M cells of rows [i0, i1) above (below) their feasible T range with the
    linear extension of the highest (lowest) feasible cell, ``slope`` per kelvin, clamped
    at big-M: the T_gen constraint as a penalty on the distance past its boundary."""
    blk = j[i0:i1]
    ok = blk < INFEASIBLE
    has = ok.any(axis=1)
    if ok.all() or not has.any():
        return
    n_t = blk.shape[1]
    r = np.flatnonzero(has & ~ok.all(axis=1))
    sub = blk[r]
    first = ok[r].argmax(axis=1)
    last = n_t - 1 - ok[r, ::-1].argmax(axis=1)
    t_first = temp[first][:, None]
    t_last = temp[last][:, None]
    j_first = sub[np.arange(r.size), first][:, None].astype(np.float64)
    j_last = sub[np.arange(r.size), last][:, None].astype(np.float64)
    hi = np.minimum(j_last + slope * (temp[None, :] - t_last), BIG)
    lo = np.minimum(j_first + slope * (t_first - temp[None, :]), BIG)
    sub = np.where(temp[None, :] > t_last, hi, np.where(temp[None, :] < t_first, lo, sub))
    blk[r] = sub.astype(np.float32)


def _extend_rows(j, soc, i0, i1, j0, j1, f0, f1, slope) -> None:
    """Fill reachable rows that cannot reach the terminal window with the linear extension
    of the nearest solved row (the terminal penalty's slope), clamped at big-M."""
    cols = slice(j0, j1)
    if f0 < i0:
        d = (soc[i0] - soc[f0:i0])[:, None]
        j[f0:i0, cols] = np.minimum(j[i0, cols][None, :] + slope * d, BIG)
    if f1 > i1:
        d = (soc[i1:f1] - soc[i1 - 1])[:, None]
        j[i1:f1, cols] = np.minimum(j[i1 - 1, cols][None, :] + slope * d, BIG)


def terminal_slope(cost_bound: float, tol: float, factor: float = 10.0) -> float:
    """Slope of a penalty: overshooting by ``tol`` costs ``factor`` times ``cost_bound``."""
    return factor * max(cost_bound, 1e-12) / tol


def terminal_cost(soc: np.ndarray, model: StageModel, slope: float) -> np.ndarray:
    """J_N: zero on the terminal window, rising linearly (``slope`` per unit SOC) outside it.

    A linear penalty rather than a big-M: bilinear interpolation reproduces it exactly
    between grid points, so the terminal constraint does not shrink the feasible set by a
    grid cell per stage (which a big-M with conservative interpolation would, when one
    step moves SOC by less than one cell). The forward pass enforces the window exactly.
    """
    dist = np.maximum(model.soc_final_min - soc, 0.0) + np.maximum(soc - model.soc_final_max, 0.0)
    return (slope * dist).astype(np.float32)


def initial_cost_to_go(model: StageModel, axes: GridAxes, j0: np.ndarray) -> float:
    si, sw, _ = axis_index_weight(np.array([model.soc_initial]), axes.soc[0],
                                  axes.soc[1] - axes.soc[0], axes.soc.size)  # fmt: skip
    ti, tw, _ = axis_index_weight(np.array([model.t_gen_initial_c]), axes.temp_c[0],
                                  axes.temp_c[1] - axes.temp_c[0], axes.temp_c.size)  # fmt: skip
    return float(interp_cost_to_go(j0, si, sw, ti, tw)[0])


def _viable_next(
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
            "SOC_FINAL",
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
            ok = (s_side.reason == 0) & (t_side.reason == 0) & son & ton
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
                first_error = _dead_end_error(model, k, soc[k], temp[k], u, soc_ax,
                                              s_side, t_side, son, ton, inside)  # fmt: skip
            stages[k] = (
                v,
                np.asarray(s_side.soc_next, np.float64),
                np.asarray(t_side.t_next_c, np.float64),
                np.asarray(t_side.cost, np.float64) * dt,
                ~np.isfinite(v),  # tried (or infeasible)
            )
        v, s_next, t_next, c_k, tried = stages[k]
        free = ~tried
        if not free.any():
            # a dead end: undo the previous stage and steer it below this state
            if k == 0 or backtracks >= budget:
                assert first_error is not None
                if backtracks:
                    hint = ""
                    if {"T_GEN_HIGH", "SOC_FINAL"} <= first_error.binding:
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
            margin = _viable_next(tv[k + 1], soc_ax, s_next, t_next)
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


def _dead_end_error(
    model, k, soc_k, temp_k, u, soc_ax, s_side, t_side, son, ton, inside
) -> InfeasibleProblemError:
    """The error for a forward-pass state without a feasible control, naming what binds."""
    reasons = np.where(s_side.reason != 0, s_side.reason, t_side.reason).astype(np.int8)
    # a next state off the grid counts as the limit it leaves by
    off = (reasons == 0) & ~son
    reasons[off] = np.where(s_side.soc_next[off] < soc_ax[0], 3, 4)
    reasons[(reasons == 0) & ~ton] = 8
    if inside is not None:
        reasons[(reasons == 0) & ~inside] = 9
    top, text = _describe(reasons, u)
    return InfeasibleProblemError(
        f"forward pass: no feasible control at {_stage_text(model, k)} from SOC "
        f"{soc_k:.5f}, T_gen {temp_k:.2f} °C; binding: {text}",
        k,
        top,
        frozenset(REASON_NAMES[int(c)] for c in np.unique(reasons) if c != 0),
    )
