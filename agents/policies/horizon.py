"""A DP over the next minutes of a mission from one state: the model-predictive
controller's per-step solve (:mod:`agents.policies.mpc`).

The offline DP (``dp_benchmark``) solves the whole mission once; a receding-horizon
controller solves a horizon at every step, where the set-up of :func:`dp_benchmark.solver.
solve` (reachability over the mission, checkpoints, thread pools) would cost more than the
solve. :class:`HorizonDP` is a lean path over the same pieces:

- the axes of a :class:`~dp_benchmark.grid.DPGrid` resolved against the powertrain
  (:func:`dp_benchmark.grid.make_axes`) and the SOC side on them
  (:func:`dp_benchmark.tables.soc_tables`), built once: the SOC side does not depend on
  the stage;
- stages of one step first, then (optionally) coarse stages of ``block_steps`` steps at
  the demand's mean over them, on fixed steps of the mission so that their tables are
  shared from step to step (:meth:`HorizonDP.schedule`): the far part of a horizon
  plans the battery's use, not the next second's command; a coarse stage is the same
  stage model over a longer step (Eq. 17, explicit Euler over it) and may have a coarser
  battery-power axis. The mean hides a block's peak: a block whose peak demand needs
  more than P_gen,max from the battery is entered only from the SOCs at which the
  battery's power limit covers the rest (its SOC floor), so that the plan charges ahead
  of a peak the genset alone cannot meet;
- the T side of every stage (:func:`dp_benchmark.tables.temp_tables` over a
  :class:`~dp_benchmark.problem.PowertrainStageModel`, i.e. the kernels of
  :mod:`exms_gym.kernels`): for the mission's own demand (perfect preview) tabulated once
  per stage on the whole T_gen axis and kept while the stage is in the horizon; for
  another preview (a noisy one) tabulated at every solve;
- per stage, a box of grid states around the states reachable from the present one: SOC
  at the SOC side's largest step per stage, T_gen within Eq. (17) at the least and the
  largest generator loss that the stage's demand allows (the thermal time constant
  C_gen/h is about 530 s, so a minute moves T_gen by a few cells), and each stage's T
  side cut to a window of the T axis around its box and the next one
  (:func:`~agents.policies.horizon_kernels.slice_tables`);
- the backward stage over the box by the offline DP's fused kernel
  (:func:`dp_benchmark.kernels.stage_kernel`, on one thread) from a terminal cost given by
  the caller, the box's edges extended as the offline DP extends its own
  (:func:`~agents.policies.horizon_kernels.extend_box`), and, where T_gen,max is within
  reach of the horizon, the viable T_gen bound per stage
  (:func:`dp_benchmark.kernels.viable_temp_kernel`);
- the first control re-minimized at the true (off-grid) state as the offline DP's forward
  pass does at a stage (:mod:`dp_benchmark.forward`): every control on the grid evaluated
  by the model at the present state and demand, those that meet every constraint of
  Eq. (18) and whose next state stays below the viable bound ranked by c_0·dt + J_1
  (:func:`dp_benchmark.kernels.interp_cost_to_go`), the lowest control among ties.

Where no first control has a finite plan the horizon is halved until one has (one stage:
the terminal cost alone), and the plan says so.
"""

from __future__ import annotations

from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np

from agents.policies.horizon_kernels import extend_box, slice_tables, temp_bounds_kernel
from dp_benchmark.backward import terminal_slope
from dp_benchmark.forward import VIABLE_MARGIN, viable_next
from dp_benchmark.grid import DPGrid, GridAxes, control_axis, make_axes
from dp_benchmark.kernels import (
    BIG,
    INFEASIBLE,
    axis_index_weight,
    interp_cost_to_go,
    stage_kernel,
    viable_temp_kernel,
)
from dp_benchmark.problem import PowertrainStageModel
from dp_benchmark.solver import T_PENALTY_FACTOR
from dp_benchmark.tables import TempTables, soc_tables, temp_tables
from exms_gym.powertrain import Powertrain
from exms_gym.reasons import Reason

__all__ = ["EDGE_CELLS", "HorizonDP", "Models", "Plan", "Terminal"]

#: the terminal cost of a solve: given the steps m the horizon covers and the window [c, d)
#: of the T axis, the cost-to-go at step k + m over (SOC grid + 2 big-M padding rows, T
#: columns c..d−1), float32, in the objective's SI unit
Terminal = Callable[[int, int, int], np.ndarray]
#: grid cells past a box's edge that :func:`extend_box` fills (a state in the box reads at
#: most two past the next stage's box: its interpolation neighbours)
EDGE_CELLS = 3


class Models(NamedTuple):
    """The stages a horizon is made of: one step each, whole blocks, the blocks' SOC floors."""

    fine: PowertrainStageModel
    coarse: PowertrainStageModel
    soc_floor: np.ndarray  # per block, the first SOC row that meets its peak demand


@dataclass(frozen=True)
class Plan:
    """The outcome of one solve: the first control and what the horizon made of it."""

    p_batt_w: float  # the first control (a grid point); NaN where none is feasible
    p_gen_w: float  # the genset power it leaves (Eq. 1 and the brake rule); NaN likewise
    value: float  # c_0·dt + J_1 at the true state (SI); inf where no plan is finite
    steps: int  # the steps planned over (fewer than asked where the horizon was halved)
    evaluations: int  # (state, control) pairs the backward stages evaluated
    viable: bool = True  # the next state stays below the viable T_gen bound
    halved: bool = False  # the horizon asked for had no finite plan and was halved


class HorizonDP:
    """Short-horizon DP solves on the grid ``grid`` for the powertrain ``pt``.

    Args:
        pt: the powertrain (its objective and cost representation define the costs).
        grid: the DP grid (its bounds resolved against ``pt`` as the offline DP does).
        mission_p_req_w: the mission's demand per step: solves without a preview of their
            own read it and share its T-side tables (perfect preview).
        dt_s: the step length.
        block_steps: the length of a coarse stage, in steps (1: every stage one step).
        block_control_w: the step of the battery-power axis of the coarse stages (default:
            the grid's); the grid's own serves every stage of one step.
        tie_rtol: ties within this fraction of the cost scale go to the lowest control.
    """

    def __init__(self, pt: Powertrain, grid: DPGrid, mission_p_req_w=None, dt_s: float = 1.0,
                 block_steps: int = 1, block_control_w: float | None = None,
                 tie_rtol: float = 4e-7):  # fmt: skip
        self.pt, self.dt_s, self.tie_rtol = pt, float(dt_s), float(tie_rtol)
        self.block = int(block_steps)
        if self.block < 1:
            raise ValueError(f"block_steps must be >= 1, got {block_steps}")
        fine = PowertrainStageModel(pt, np.zeros(1), self.dt_s)
        self.axes: GridAxes = make_axes(grid, fine)
        coarse = PowertrainStageModel(pt, np.zeros(1), self.dt_s * self.block)
        u = self.axes.p_batt_w
        u_block = u if block_control_w is None else control_axis(u[0], u[-1], block_control_w)
        # the axes of each kind of stage: the same states, each its own controls
        self.kind_axes = (self.axes, GridAxes(self.axes.soc, self.axes.temp_c, u_block, grid))
        self.st = (soc_tables(fine, self.axes), soc_tables(coarse, self.kind_axes[1]))
        # the largest SOC step of a stage of each kind, in rows
        self.soc_reach = tuple(
            float(np.max(np.abs(st.s_next - self.axes.soc[:, None])[st.reason == Reason.OK]))
            / (self.axes.soc[1] - self.axes.soc[0])
            for st in self.st
        )
        g = pt.kernel_params.genset
        # P_loss,gen along the line over P_gen (its interpolation stays within the table):
        # the largest at or below each P_gen column, the least at or above it
        loss = g.tables[3]
        self.loss_cummax = np.maximum.accumulate(loss.max(axis=0))
        self.loss_cummin = np.minimum.accumulate(loss.min(axis=0)[::-1])[::-1]
        self.thermal = (float(g.h_w_per_k), float(g.c_j_per_k), float(g.t_amb_c))
        self.t_max_c = float(pt.t_gen_max_c)
        p = np.linspace(pt.p_gen_min_w, pt.p_gen_max_w, 64)
        cost = pt.genset_step(self.axes.temp_c[:, None], p[None, :], self.dt_s).cost
        self.cost_rate_bound = float(np.max(np.abs(cost)))  # per second
        # the battery's discharge limit on the SOC axis, for the blocks' SOC floors
        self.p_batt_hi_w = np.asarray(pt.battery_power_limits_w(self.axes.soc)[1], float)
        self.mission: Models | None = None
        # blocks start at multiples of their length from this step: the mission's end is
        # the end of a block
        self.offset = 0
        if mission_p_req_w is not None:
            self.offset = int(np.size(mission_p_req_w)) % self.block
            self.mission = self._models(np.asarray(mission_p_req_w, float), 0)
        # the perfect preview's T side: per (kind, stage) on the whole axis, and cut to windows
        self._tables: dict[tuple[int, int], TempTables] = {}
        self._local: dict[tuple[int, int, int, int], TempTables] = {}

    @property
    def n_mission(self) -> int:
        return 0 if self.mission is None else self.mission[0].n_stages

    def _models(self, p_req: np.ndarray, k: int) -> Models:
        """Stage models of the steps of ``p_req`` (the first is step k) and of the whole
        blocks among them (see :meth:`schedule`; at their demand's mean), and each block's
        SOC floor: the first SOC row from which the battery's limit and the genset at
        P_gen,max meet the block's peak demand with a battery power of the grid (0 where
        the genset alone meets it)."""
        b, o = self.block, self.offset
        first = self._first_block(k)
        n_blocks = max((k + p_req.size - o) // b - first, 0)
        rows = o + first * b - k + np.arange(n_blocks * b)
        blocks = p_req[rows].reshape(n_blocks, b) if n_blocks else np.zeros((1, 1))
        return Models(PowertrainStageModel(self.pt, p_req, self.dt_s),
                      PowertrainStageModel(self.pt, blocks.mean(axis=1), self.dt_s * b),
                      self._soc_floor(blocks))  # fmt: skip

    def _soc_floor(self, blocks: np.ndarray) -> np.ndarray:
        """Per block (a row of per-step demands), the first SOC row from which the battery
        meets its peak with the genset at P_gen,max: the SOC whose discharge limit covers the
        peak's excess over P_gen,max, plus the charge the steps before the peak take out at
        the least (their own excess; 0 where the genset alone meets the block)."""
        excess = np.maximum(blocks - self.pt.p_gen_max_w, 0.0)
        peak = np.argmax(blocks, axis=1)
        need = excess[np.arange(blocks.shape[0]), peak]
        before = np.where(np.arange(blocks.shape[1])[None, :] < peak[:, None], excess, 0.0)
        # a one-step stage commands a battery power of its grid: the first at or above it
        u = self.axes.p_batt_w
        on_grid = np.searchsorted(u, need, side="left")
        need_u = np.where(on_grid < u.size, u[np.minimum(on_grid, u.size - 1)], np.inf)
        soc = self.axes.soc
        at = np.searchsorted(np.maximum.accumulate(self.p_batt_hi_w), need_u, side="left")
        at_soc = soc[np.minimum(at, soc.size - 1)]
        q_v = self.pt.battery.capacity_c * np.asarray(self.pt.battery.ocv_pack_v(at_soc), float)
        floor_soc = at_soc + before.sum(axis=1) * self.dt_s / q_v
        floor = np.where(at >= soc.size, soc.size, np.searchsorted(soc, floor_soc - 1e-12))
        return np.where(need > 0.0, floor, 0).astype(np.int64)

    def _first_block(self, k: int) -> int:
        """The index of the first block that starts at or after step k."""
        return -(-(k - self.offset) // self.block)

    def schedule(self, k: int, n: int, fine: int) -> tuple[np.ndarray, np.ndarray, int]:
        """The stages of a horizon of ``n`` steps from step k: ``fine`` steps or more of one
        step, then blocks, block i over the steps [o + i·b, o + (i + 1)·b) (b the block
        length, o the mission's length modulo b, so that the last block ends with the
        mission and a block's tables serve every step that sees it). Returns each stage's
        kind (0: a step, 1: a block) and absolute index (step or block), and the steps the
        horizon covers (it ends on the last whole block, or at the mission's end)."""
        b, o = self.block, self.offset
        first = self._first_block(k + max(fine, 1))
        start = o + first * b
        blocks = (k + n - start) // b if b > 1 else 0
        if blocks < 1:
            return np.zeros(n, np.int64), np.arange(k, k + n), n
        kind = [np.zeros(start - k, np.int64), np.ones(blocks, np.int64)]
        index = [np.arange(k, start), first + np.arange(blocks)]
        end = start + blocks * b
        if k + n == self.n_mission and end < k + n:  # the mission's end, exactly
            kind.append(np.zeros(k + n - end, np.int64))
            index.append(np.arange(end, k + n))
            end = k + n
        return np.concatenate(kind), np.concatenate(index), end - k

    # -- the reachable window ------------------------------------------------------------
    def temp_bounds(self, t_gen_c: float, p_req_w: np.ndarray, dt_s: np.ndarray):
        """Bounds of T_gen over the stages from ``t_gen_c`` under their demand ``p_req_w``
        and lengths ``dt_s``: Eq. (17) at the least and the largest generator loss over the
        genset powers the stage's controls leave (T' rises with T and with the loss, so
        they bound every path)."""
        h, c, t_amb = self.thermal
        u = self.axes.p_batt_w
        g = self.pt.kernel_params.genset
        lo_p = np.clip(p_req_w - u[-1], g.p_gen_min_w, g.p_gen_max_w)
        hi_p = np.clip(p_req_w - u[0], g.p_gen_min_w, g.p_gen_max_w)
        cols = self.loss_cummax.size
        i_hi = np.clip(np.ceil((hi_p - g.p_tab0_w) / g.p_dx_w), 0, cols - 1).astype(np.int64)
        i_lo = np.clip(np.floor((lo_p - g.p_tab0_w) / g.p_dx_w), 0, cols - 1).astype(np.int64)
        lo = np.empty(p_req_w.size + 1)
        hi = np.empty(p_req_w.size + 1)
        lo[0] = hi[0] = t_gen_c
        temp_bounds_kernel(lo, hi, self.loss_cummin[i_lo], self.loss_cummax[i_hi],
                           1.0 - dt_s * h / c, dt_s / c, h * t_amb)  # fmt: skip
        return lo, hi

    def soc_rows(self, soc: float, reach: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """SOC rows [lo, hi) around the SOC reachable after each stage from ``soc``, the
        stages moving SOC by at most ``reach`` rows each."""
        s = self.axes.soc
        f = (soc - s[0]) / (s[1] - s[0])
        r = np.concatenate([[0.0], np.cumsum(reach)])
        lo = np.clip(np.floor(f - r + 1e-9), 0, s.size - 1).astype(np.int64)
        hi = np.clip(np.ceil(f + r - 1e-9), 0, s.size - 1).astype(np.int64) + 1
        return lo, hi

    # -- one solve -----------------------------------------------------------------------
    def solve(self, soc: float, t_gen_c: float, n: int, terminal: Terminal, *, k: int = 0,
              p_req_w=None, fine: int | None = None) -> Plan:  # fmt: skip
        """Plan over ``n`` steps from step k at the true state (``soc``, ``t_gen_c``): the
        mission's demand (perfect preview), or ``p_req_w`` (the demand of steps k..k+n−1 as
        previewed, the present one first); ``fine`` steps of one step before the blocks
        (default: all); J at the end from ``terminal``."""
        if k + n > self.n_mission and (p_req_w is None or self.mission is not None):
            raise ValueError(f"steps {k}..{k + n - 1} lie outside the mission's "
                             f"{self.n_mission}")  # fmt: skip
        if p_req_w is None:
            if self.mission is None:
                raise ValueError("no mission demand and no preview to plan over")
            for key in [key for key in self._tables if self._done(key, k)]:
                del self._tables[key]
            for key4 in [key4 for key4 in self._local if self._done(key4, k)]:
                del self._local[key4]
        elif np.size(p_req_w) < n:
            raise ValueError(f"a preview of {np.size(p_req_w)} steps for a horizon of {n}")
        fine = n if fine is None else int(fine)
        evaluations = 0
        halved = False
        while True:
            kind, index, steps = self.schedule(k, n, fine)
            if p_req_w is None:
                assert self.mission is not None
                models, shared = self.mission, True
            else:
                models, shared = self._models(np.asarray(p_req_w, float)[:n], k), False
                index = index - np.where(kind == 0, k, self._first_block(k))
            plan = self._solve(soc, t_gen_c, kind, index, steps, terminal, models, shared)
            evaluations += plan.evaluations
            if np.isfinite(plan.value) or n == 1 or not np.isfinite(plan.p_batt_w):
                return Plan(plan.p_batt_w, plan.p_gen_w, plan.value, steps, evaluations,
                            plan.viable, halved)  # fmt: skip
            n = max(n // 2, 1)
            fine = min(fine, n)
            halved = True

    def _done(self, key: tuple[int, ...], k: int) -> bool:
        """Whether a cached stage lies before step k."""
        return key[1] < k if key[0] == 0 else self.offset + (key[1] + 1) * self.block <= k

    def _stage_tables(self, models, kind: int, m: int, c: int, d: int, shared: bool):
        """The T side of stage ``m`` of ``kind`` on the T columns [c, d)."""
        ax, model = self.kind_axes[kind], models[kind]
        dt = model.dt_s
        if not shared:
            local = GridAxes(ax.soc, ax.temp_c[c:d], ax.p_batt_w, ax.grid)
            return temp_tables(model, local, m, dt)
        hit = self._local.get((kind, m, c, d))
        if hit is not None:
            return hit
        g = self._tables.get((kind, m))
        if g is None:
            g = self._tables[(kind, m)] = temp_tables(model, ax, m, dt)
        assert g.t_next_c is not None
        n_u, n = g.t_idx.shape[0], d - c
        idx = np.empty((n_u, n), np.int32)
        w = np.empty((n_u, n), np.float32)
        cost = np.empty((n_u, n), np.float32)
        first_last = np.empty(2, np.int64)
        slice_tables(g.t_idx, g.t_w, g.t_cost, c, d, idx, w, cost, first_last)
        t_next = np.ascontiguousarray(g.t_next_c[:, c:d])
        out = TempTables(idx, w, cost, g.reason[:, c:d], int(first_last[0]), int(first_last[1]),
                         t_next)  # fmt: skip
        self._local[(kind, m, c, d)] = out
        return out

    def _solve(self, soc, t_gen_c, kind, index, steps, terminal, models, shared) -> Plan:
        ax = self.axes
        temp, n_s, n_t = ax.temp_c, ax.soc.size, ax.temp_c.size
        d_t = temp[1] - temp[0]
        n = kind.size
        dt = np.where(kind == 0, self.dt_s, self.dt_s * self.block)
        p_req = np.where(kind == 0, models[0].p_req_w[np.where(kind == 0, index, 0)],
                         models[1].p_req_w[np.where(kind == 1, index, 0)])  # fmt: skip
        t_lo, t_hi = self.temp_bounds(t_gen_c, p_req, dt)
        c_lo = np.clip(np.floor((t_lo - temp[0]) / d_t + 1e-9), 0, n_t - 1).astype(np.int64)
        c_hi = np.clip(np.ceil((t_hi - temp[0]) / d_t - 1e-9), 0, n_t - 1).astype(np.int64) + 1
        # the T columns of stage j's tables: its box and the next one's, and their edges
        w_lo = np.maximum(np.minimum(c_lo[:-1], c_lo[1:]) - EDGE_CELLS, 0)
        w_hi = np.minimum(np.maximum(c_hi[:-1], c_hi[1:]) + EDGE_CELLS, n_t)
        r_lo, r_hi = self.soc_rows(soc, np.asarray(self.soc_reach)[kind])
        a, b = int(w_lo[n - 1]), int(w_hi[n - 1])
        j_end = np.ascontiguousarray(terminal(steps, a, b), dtype=np.float32)
        if j_end.shape != (n_s + 2, b - a):
            raise ValueError(f"terminal cost of shape {j_end.shape}, expected {(n_s + 2, b - a)}")
        j_next = np.full((n_s + 2, n_t), BIG, np.float32)
        j_next[:, a:b] = j_end
        finite = j_end[j_end < INFEASIBLE]
        bound = float(dt.sum()) * self.cost_rate_bound
        scale = (float(np.max(np.abs(finite))) if finite.size else 0.0) + bound
        tie_tol = np.float32(self.tie_rtol * scale)
        slope_cell = terminal_slope(bound, d_t, T_PENALTY_FACTOR) * d_t
        # far from T_gen,max within the horizon no T-side constraint binds: the bound is it
        hot = float(t_hi.max()) > self.t_max_c - 2.0 * d_t
        tv_next = np.full(n_s + 1, -np.inf)
        tv_next[:n_s] = self.t_max_c
        pol = np.zeros((n_s, n_t), np.uint16)
        evaluations = 0
        with _one_thread():
            for j in range(n - 1, 0, -1):
                c, d = int(w_lo[j]), int(w_hi[j])
                st = self.st[kind[j]]
                tt = self._stage_tables(models, int(kind[j]), int(index[j]), c, d, shared)
                u_lo = np.maximum(st.u_lo, tt.u_first).astype(np.int32)
                u_hi = np.maximum(np.minimum(st.u_hi, tt.u_last), u_lo).astype(np.int32)
                i0, i1 = int(r_lo[j]), int(r_hi[j])
                j0, j1 = int(c_lo[j]) - c, int(c_hi[j]) - c
                if hot:
                    tv = np.full(n_s + 1, -np.inf)
                    viable_temp_kernel(tv_next, st.s_idx, st.s_w, u_lo, u_hi, tt.t_next_c,
                                       temp[c:d], self.t_max_c, i0, i1, tv)  # fmt: skip
                    tv[max(i0 - EDGE_CELLS, 0) : i0] = tv[i0]
                    tv[i1 : min(i1 + EDGE_CELLS, n_s)] = tv[i1 - 1]
                    tv_next = tv
                j_out = np.full((n_s + 2, n_t), BIG, np.float32)
                view = j_out[:, c:d]
                evaluations += int(
                    stage_kernel(
                        j_next[:, c:d],
                        st.s_idx,
                        st.s_w,
                        u_lo,
                        u_hi,
                        tt.t_idx,
                        tt.t_w,
                        tt.t_cost,
                        i0,
                        i1,
                        j0,
                        j1,
                        tie_tol,
                        view,
                        pol[:, c:d],
                    )  # fmt: skip
                )
                extend_box(view, i0, i1, j0, j1, n_s, temp[c:d], self.t_max_c, slope_cell,
                           EDGE_CELLS)  # fmt: skip
                if kind[j] == 1 and models.soc_floor[index[j]] > 0:  # below it, the peak fails
                    j_out[: models.soc_floor[index[j]]] = BIG
                j_next = j_out
            plan = self._first(soc, t_gen_c, models[0], int(index[0]), j_next, tv_next)
        return Plan(plan.p_batt_w, plan.p_gen_w, plan.value, steps, evaluations, plan.viable)

    def _first(self, soc, t_gen_c, model, k0, j1, tv1) -> Plan:
        """The first control at the true state against J_1 (see the module docstring)."""
        u = self.axes.p_batt_w
        s_ax, t_ax = self.axes.soc, self.axes.temp_c
        s_side = model.soc_side(np.full(u.size, soc), u)
        t_side = model.temp_side(k0, np.full(u.size, t_gen_c), u)
        si, sw, son = axis_index_weight(s_side.soc_next, s_ax[0], s_ax[1] - s_ax[0], s_ax.size)
        ti, tw, ton = axis_index_weight(t_side.t_next_c, t_ax[0], t_ax[1] - t_ax[0], t_ax.size)
        ok = (s_side.reason == Reason.OK) & (t_side.reason == Reason.OK) & son & ton
        if not ok.any():
            return Plan(np.nan, np.nan, np.inf, 0, 0, False)
        v = np.full(u.size, np.inf)
        v[ok] = t_side.cost[ok] * self.dt_s + interp_cost_to_go(j1, si[ok], sw[ok], ti[ok], tw[ok])
        v[v >= INFEASIBLE] = np.inf
        margin = viable_next(tv1, s_ax, np.asarray(s_side.soc_next), np.asarray(t_side.t_next_c))
        inside = ok & (margin >= VIABLE_MARGIN * (t_ax[1] - t_ax[0]))
        if inside.any():
            vv = np.where(inside, v, np.inf)
            v_min = float(np.min(vv))
            if np.isfinite(v_min):
                best = int(np.flatnonzero(vv <= v_min + self.tie_rtol * (abs(v_min) + 1e-30))[0])
            else:  # no finite plan: the caller shortens the horizon
                best = int(np.flatnonzero(inside)[0])
        else:  # nothing stays within the bound: the least violation first, then the cost
            mm = np.where(ok, margin, -np.inf)
            top = np.flatnonzero(mm >= float(np.max(mm)) - 1e-9)
            best = int(top[np.argmin(v[top])])
            v_min = float(v[best])
        p_gen, _ = self.pt.generator_power_w(model.p_req_w[k0], u[best])
        return Plan(float(u[best]), float(p_gen), v_min, 0, 0, bool(inside.any()))


@contextmanager
def _one_thread():
    """The kernel on one thread: a stage of a short horizon is far too small for a team."""
    before = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        yield
    finally:
        numba.set_num_threads(before)
