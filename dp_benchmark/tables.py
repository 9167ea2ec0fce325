"""The two halves of the stage model, tabulated on the grid for the kernels.

The SOC side (:func:`soc_tables`) does not depend on the stage and is tabulated once over
(SOC grid × control grid); the T side (:func:`temp_tables`) is tabulated per stage over
(control grid × T grid). Both turn the model's next states into interpolation indices and
weights on their axis and mark every infeasible pair with its reason code
(:class:`exms_gym.reasons.Reason`); a next state off the grid counts as the limit it
leaves by.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dp_benchmark.grid import GridAxes
from dp_benchmark.kernels import BIG, axis_index_weight
from dp_benchmark.problem import StageModel
from exms_gym.reasons import Reason

__all__ = ["SocTables", "TempTables", "soc_tables", "temp_tables", "terminal_soc_tables"]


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


def soc_tables(model: StageModel, axes: GridAxes) -> SocTables:
    """The SOC side over (SOC grid × control grid), the same at every stage."""
    soc, u = axes.soc, axes.p_batt_w
    side = model.soc_side(soc[:, None], u[None, :])
    n_s = soc.size
    d = soc[1] - soc[0]
    idx, w, on = axis_index_weight(side.soc_next, soc[0], d, n_s)
    reason = np.asarray(side.reason, np.int8).copy()
    below = side.soc_next < soc[0]
    reason[(reason == Reason.OK) & ~on & below] = Reason.SOC_LOW
    reason[(reason == Reason.OK) & ~on & ~below] = Reason.SOC_HIGH
    ok = reason == Reason.OK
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
    feasible = st.reason == Reason.OK
    ok = feasible & inside
    n_s, n_u = st.s_idx.shape
    reason = np.where(feasible & ~inside, np.int8(Reason.SOC_FINAL), st.reason).astype(np.int8)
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
    """The T side of stage ``k`` over (control grid × T grid), its cost·dt in float32."""
    t, u = axes.temp_c, axes.p_batt_w
    side = model.temp_side(k, t[None, :], u[:, None])  # [n_u, n_temp]
    n_t = t.size
    idx, w, on = axis_index_weight(side.t_next_c, t[0], t[1] - t[0], n_t)
    reason = np.asarray(side.reason, np.int8).copy()
    t_side_only = (reason == Reason.OK) | (reason == Reason.T_GEN_HIGH)
    t_next = np.where(t_side_only, np.asarray(side.t_next_c, np.float64), np.inf)
    reason[(reason == Reason.OK) & ~on & (side.t_next_c > t[-1])] = Reason.T_GEN_HIGH
    # grid states above T_gen,max (the axis ends at the first point at or past it) are
    # infeasible; they only carry the linear extension that interpolation next to it reads
    reason[(reason == Reason.OK) & (t[None, :] > model.t_gen_max_c + 1e-9)] = Reason.T_GEN_HIGH
    ok = (reason == Reason.OK) & on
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
