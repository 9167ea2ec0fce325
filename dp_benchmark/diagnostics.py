"""Why a DP problem is infeasible: the error and the messages that name the binding constraint.

Every refusal of the solver is an :class:`InfeasibleProblemError` that names the stage and
the constraint that binds there (a :class:`exms_gym.reasons.Reason` name), with the P_batt
ranges over which each constraint binds. The reachability bounds
(:mod:`dp_benchmark.reachability`) raise it before the backward pass, the backward pass
(:func:`empty_box_error`) at a stage whose whole box is infeasible, the forward pass
(:func:`dead_end_error`) at a state without a feasible control, which, where T_gen does
not bind, is the grid's fault and said so (:func:`coarse_grid_error`).
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from dp_benchmark.grid import GridAxes
from dp_benchmark.kernels import INFEASIBLE
from dp_benchmark.problem import StageModel
from dp_benchmark.tables import SocTables, TempTables, temp_tables
from exms_gym.reasons import Reason, reason_name

__all__ = [
    "InfeasibleProblemError",
    "coarse_grid_error",
    "dead_end_error",
    "describe_reasons",
    "empty_box_error",
    "stage_text",
]

# Key of the (state, control) pairs that are feasible now but lead to an infeasible next
# state (not a reason code: no constraint binds at the stage itself).
_LEADS_NOWHERE = -1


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
        self.soc_reach = 0.0  # at a forward dead end: the largest SOC change of the stage
        self.coarse_grid = False  # the grid's fault, not the problem's (coarse_grid_error)

    @property
    def verdict(self) -> str:
        """One word for tables: ``infeasible``, or ``grid too coarse``."""
        return "grid too coarse" if self.coarse_grid else "infeasible"


def stage_text(model: StageModel, k: int) -> str:
    """Stage ``k`` as a message names it: index, time and demand."""
    return f"stage {k} (t = {k * model.dt_s:g} s, P_req = {model.p_req_w[k] / 1e3:.1f} kW)"


def describe_reasons(reasons: np.ndarray, u: np.ndarray) -> tuple[str, str]:
    """The most frequent binding constraint and the P_batt ranges where each one binds."""
    counts = Counter(int(r) for r in reasons if r != Reason.OK)
    if not counts:
        return Reason.OK.name, "no binding constraint"
    top = reason_name(counts.most_common(1)[0][0])
    parts = []
    for code, _ in counts.most_common():
        sel = u[reasons == code]
        parts.append(
            f"{reason_name(code)} for P_batt in [{sel.min() / 1e3:.1f}, {sel.max() / 1e3:.1f}] kW"
        )
    return top, "; ".join(parts)


def _box_binding(
    st: SocTables, tt: TempTables, rows: slice, cols: slice, mask: np.ndarray
) -> tuple[Counter, dict[int, np.ndarray]]:
    """Over the (state, control) pairs of the masked states [rows × cols]: how often each
    constraint binds at once (SOC side first, then T side) and for which controls; key
    ``_LEADS_NOWHERE`` counts the pairs that are feasible now but lead to an infeasible
    next state."""
    s = st.reason[rows]  # [R, U]
    t = tt.reason[:, cols]  # [U, C]
    m = mask.astype(np.float64)
    # pairs with a feasible SOC side, per (control, T column)
    free = (s == Reason.OK).T.astype(np.float64) @ m  # [U, C]
    per_row = m.sum(axis=1)  # masked columns per row
    counts: Counter = Counter()
    controls: dict[int, np.ndarray] = {}
    for code in np.unique(s[s != Reason.OK]):
        hit = (s == code) * per_row[:, None]
        if hit.sum() > 0:
            counts[int(code)] = int(hit.sum())
            controls[int(code)] = hit.sum(axis=0) > 0
    for code in np.unique(t):
        hit = free * (t == code)
        if hit.sum() > 0:
            key = _LEADS_NOWHERE if code == Reason.OK else int(code)
            counts[key] += int(hit.sum())
            controls[key] = controls.get(key, np.zeros(t.shape[0], bool)) | (hit.sum(axis=1) > 0)
    return counts, controls


def empty_box_error(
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
        f"{reason_name(c)} for P_batt in [{u[controls[c]].min() / 1e3:.1f}, "
        f"{u[controls[c]].max() / 1e3:.1f}] kW"
        for c, _ in counts.most_common()
        if c != _LEADS_NOWHERE
    ]
    now = Counter({c: v for c, v in counts.items() if c != _LEADS_NOWHERE})
    top = reason_name(now.most_common(1)[0][0]) if now else None
    if _LEADS_NOWHERE in counts:
        later, at = None, None
        for kk in range(k + 1, min(k + 1 + look_ahead, model.n_stages)):
            a, b, c, d = (int(v) for v in box[kk, :4])
            bad = ~(cost_to_go[kk, a:b, c:d] < INFEASIBLE)
            if not bad.any():
                continue
            tk = temp_tables(model, axes, kk, model.dt_s)
            ck, _ = _box_binding(st, tk, slice(a, min(b, n_s)), slice(c, d), bad)
            ck.pop(_LEADS_NOWHERE, None)
            if ck:
                later, at = reason_name(ck.most_common(1)[0][0]), kk
                break
        if later is None:
            later, at = Reason.SOC_FINAL.name, model.n_stages
        sel = u[controls[_LEADS_NOWHERE]]
        parts.append(
            f"P_batt in [{sel.min() / 1e3:.1f}, {sel.max() / 1e3:.1f}] kW is feasible now but "
            f"leads only to infeasible states, where {later} binds from stage {at} on"
        )
        if top is None or counts[_LEADS_NOWHERE] >= now.most_common(1)[0][1]:
            top = later
    return InfeasibleProblemError(
        f"infeasible problem: no grid state in the reachable box at {stage_text(model, k)} "
        f"(SOC [{axes.soc[i0]:.4f}, {axes.soc[i1 - 1]:.4f}], T_gen [{axes.temp_c[j0]:.1f}, "
        f"{axes.temp_c[j1 - 1]:.1f}] °C) can reach the end feasibly; binding: " + "; ".join(parts),
        k,
        top if top is not None else Reason.SOC_FINAL.name,
    )


def dead_end_error(
    model, k, soc_k, temp_k, u, soc_ax, s_side, t_side, son, ton, inside
) -> InfeasibleProblemError:
    """The error for a forward-pass state without a feasible control, naming what binds."""
    reasons = np.where(s_side.reason != Reason.OK, s_side.reason, t_side.reason).astype(np.int8)
    # a next state off the grid counts as the limit it leaves by
    off = (reasons == Reason.OK) & ~son
    reasons[off] = np.where(s_side.soc_next[off] < soc_ax[0], Reason.SOC_LOW, Reason.SOC_HIGH)
    reasons[(reasons == Reason.OK) & ~ton] = Reason.T_GEN_HIGH
    if inside is not None:
        reasons[(reasons == Reason.OK) & ~inside] = Reason.SOC_FINAL
    top, text = describe_reasons(reasons, u)
    err = InfeasibleProblemError(
        f"forward pass: no feasible control at {stage_text(model, k)} from SOC "
        f"{soc_k:.5f}, T_gen {temp_k:.2f} °C; binding: {text}",
        k,
        top,
        frozenset(reason_name(c) for c in np.unique(reasons) if c != Reason.OK),
    )
    moved = np.abs(np.asarray(s_side.soc_next, float) - soc_k)[s_side.reason == Reason.OK]
    err.soc_reach = float(moved.max()) if moved.size else 0.0
    return err


def coarse_grid_error(
    err: InfeasibleProblemError, d_soc: float, backtracks: int = 0
) -> InfeasibleProblemError:
    """A forward dead end where T_gen does not bind, said as what it is: the grid's fault.

    Such a problem passed the reachability check (the terminal window can be reached from
    the initial state within the SOC limits) and the backward pass found a path on the
    grid; the path at continuous state, steered by the interpolated cost-to-go, still
    ran into a state from which the window cannot be reached. That is the resolution of
    the SOC axis, most of all where one stage moves SOC by less than a cell."""
    cells = ""
    if 0.0 < err.soc_reach < d_soc:
        cells = (
            f"; d_soc = {d_soc:g} is {d_soc / err.soc_reach:.3g} times the largest change of "
            f"SOC in one stage ({err.soc_reach:.2g}), so the cost-to-go cannot tell one "
            "stage's move from another"
        )
    undone = f" (not avoided by {backtracks} stages of backtracking)" if backtracks else ""
    out = InfeasibleProblemError(
        f"the grid is too coarse for this problem: {err}{undone}; the problem passed the "
        f"reachability check, and its path on the grid does not hold at continuous "
        f"state{cells}; refine d_soc (the quick grid has 0.001)",
        err.stage,
        err.reason,
        err.binding,
    )
    out.soc_reach, out.coarse_grid = err.soc_reach, True
    return out
