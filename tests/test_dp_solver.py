"""The DP solver against brute force, its own interpolation error, constraints and refusals."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from dp_benchmark.diagnostics import InfeasibleProblemError
from dp_benchmark.grid import DPGrid, GridAxes
from dp_benchmark.kernels import (
    BIG,
    stage_kernel,
    stage_kernel_stencil,
    stage_numpy,
    stencil_coefficients,
)
from dp_benchmark.problem import SocSide, TableStageModel, TempSide
from dp_benchmark.solver import solve
from dp_benchmark.synthetic import synthetic_arrays
from dp_benchmark.tables import soc_tables, temp_tables


class OnGridModel:
    """A tiny problem whose transitions land exactly on grid points, with random costs."""

    def __init__(self, n_stages: int = 5, seed: int = 0) -> None:
        rng = np.random.default_rng(seed)
        self.dt_s = 1.0
        self.p_req_w = np.zeros(n_stages)
        self.soc_min, self.soc_max = 0.4, 0.8
        self.soc_initial = 0.6
        self.soc_final_min, self.soc_final_max = 0.6 - 1e-9, 0.6 + 1e-9
        self.t0_c, self.t_gen_initial_c, self.t_gen_max_c = 25.0, 25.0, 28.0
        self.cost_unit = "1"
        self.u = np.array([-2.0, -1.0, 0.0, 1.0, 2.0])
        self.temp = np.arange(25.0, 29.0)
        # cost[k, T index, u index], generic so that the optimum is unique
        self.cost = rng.uniform(1.0, 2.0, (n_stages, self.temp.size, self.u.size))

    @property
    def n_stages(self) -> int:
        return self.p_req_w.size

    def p_batt_range_w(self):
        return -2.0, 2.0

    def soc_side(self, soc, p):
        soc, p = np.broadcast_arrays(np.asarray(soc, float), np.asarray(p, float))
        nxt = np.round((soc - 0.1 * p) * 10) / 10
        reason = np.where(nxt < 0.4 - 1e-9, 3, np.where(nxt > 0.8 + 1e-9, 4, 0))
        return SocSide(nxt, reason.astype(np.int8))

    def temp_side(self, k, t, p):
        t, p = np.broadcast_arrays(np.asarray(t, float), np.asarray(p, float))
        nxt = np.where(p < 0, t + 1.0, np.maximum(t - 1.0, 25.0))  # charging heats the genset
        ti = np.clip(np.round(t - 25.0).astype(int), 0, self.temp.size - 1)
        ui = np.round(p + 2.0).astype(int)
        reason = np.where(nxt > self.t_gen_max_c + 1e-9, 8, 0).astype(np.int8)
        return TempSide(nxt, self.cost[k, ti, ui], reason)


def _axes(m: OnGridModel) -> GridAxes:
    return GridAxes(np.round(np.arange(0.4, 0.81, 0.1), 10), m.temp, m.u, DPGrid(0.1, 1.0, 1.0))


def _enumerate(m: OnGridModel) -> tuple[float, tuple[int, ...]]:
    best = (np.inf, ())
    for seq in itertools.product(range(m.u.size), repeat=m.n_stages):
        soc, t, total = m.soc_initial, m.t_gen_initial_c, 0.0
        for k, ui in enumerate(seq):
            s = m.soc_side(soc, m.u[ui])
            g = m.temp_side(k, t, m.u[ui])
            if s.reason != 0 or g.reason != 0:
                break
            total += float(g.cost)
            soc, t = float(s.soc_next), float(g.t_next_c)
        else:
            if m.soc_final_min <= soc <= m.soc_final_max and total < best[0]:
                best = (total, seq)
    return best


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("kernel", ["numba", "fused", "numpy"])
def test_dp_equals_exhaustive_enumeration(seed, kernel):
    m = OnGridModel(n_stages=5, seed=seed)
    cost, seq = _enumerate(m)
    sol = solve(m, _axes(m), kernel=kernel)
    assert sol.optimal_cost_grid == pytest.approx(cost, rel=1e-6)
    assert sol.forward_cost == pytest.approx(cost, rel=1e-9)
    assert tuple(sol.control_index) == seq


def test_dp_detects_a_cheaper_path_than_greedy():
    """The DP beats the myopic policy that a stage-by-stage choice gives.

    Greedy: at each stage the control of least running cost among those that keep the
    terminal window reachable (checked by enumerating the remaining stages), so that it
    is a feasible policy; on this problem it costs 6.43 against the optimum 5.43. The DP
    must find the enumerated optimum and so be cheaper than greedy.
    """
    m = OnGridModel(n_stages=5, seed=3)

    def step(k, soc, t, ui):
        s = m.soc_side(soc, m.u[ui])
        g = m.temp_side(k, t, m.u[ui])
        ok = s.reason == 0 and g.reason == 0
        return ok, float(s.soc_next), float(g.t_next_c), float(g.cost)

    def completes(k, soc, t):
        if k == m.n_stages:
            return m.soc_final_min <= soc <= m.soc_final_max
        for ui in range(m.u.size):
            ok, s2, t2, _ = step(k, soc, t, ui)
            if ok and completes(k + 1, s2, t2):
                return True
        return False

    soc, t, greedy = m.soc_initial, m.t_gen_initial_c, 0.0
    for k in range(m.n_stages):
        options = []
        for ui in range(m.u.size):
            ok, s2, t2, c = step(k, soc, t, ui)
            if ok and completes(k + 1, s2, t2):
                options.append((c, ui, s2, t2))
        c, _, soc, t = min(options)
        greedy += c
    assert m.soc_final_min <= soc <= m.soc_final_max
    cost, _ = _enumerate(m)
    sol = solve(m, _axes(m))
    assert sol.forward_cost == pytest.approx(cost, rel=1e-9)
    assert greedy - sol.forward_cost > 0.5


def _kernel_inputs(seed: int = 0):
    m = TableStageModel(synthetic_arrays(n_stages=5, seed=seed))
    from dp_benchmark.grid import make_axes

    ax = make_axes(DPGrid(0.004, 3.0, 3000.0), m)
    st = soc_tables(m, ax)
    tt = temp_tables(m, ax, 2, 1.0)
    n_s, n_t, _ = ax.shape
    rng = np.random.default_rng(seed)
    j = rng.uniform(0.0, 1.0, (n_s + 2, n_t)).astype(np.float32)
    j[n_s:] = BIG
    j[rng.random((n_s + 2, n_t)) < 0.05] = BIG  # some infeasible grid states
    u_lo = np.maximum(st.u_lo, tt.u_first).astype(np.int32)
    u_hi = np.maximum(np.minimum(st.u_hi, tt.u_last), u_lo).astype(np.int32)
    return ax, st, tt, j, u_lo, u_hi


@pytest.mark.parametrize("seed", [0, 1])
def test_kernels_agree_with_plain_numpy(seed):
    ax, st, tt, j, u_lo, u_hi = _kernel_inputs(seed)
    n_s, n_t, _ = ax.shape
    outs = []
    for fn in ("numpy", "gather", "stencil"):
        out = np.full_like(j, BIG)
        pol = np.zeros((n_s, n_t), np.uint16)
        args = (j, st.s_idx, st.s_w, u_lo, u_hi)
        if fn == "stencil":
            coef = stencil_coefficients(tt.t_idx, tt.t_w, tt.t_cost)
            assert coef is not None
            ev = stage_kernel_stencil(*args, coef, 0, n_s, 0, n_t, np.float32(0), 4, out, pol)
        else:
            f = stage_numpy if fn == "numpy" else stage_kernel
            ev = f(*args, tt.t_idx, tt.t_w, tt.t_cost, 0, n_s, 0, n_t, np.float32(0), out, pol)
        outs.append((out, pol, ev))
    ref_j, ref_pol, ref_ev = outs[0]
    for out, pol, ev in outs[1:]:
        assert ev == ref_ev
        np.testing.assert_allclose(out, ref_j, rtol=2e-6)
        feasible = ref_j[:n_s] < 1e18
        assert feasible.any() and (~feasible).any()
        assert (pol[feasible] == ref_pol[feasible]).mean() > 0.999


def _synthetic(n_stages=60, **kw) -> TableStageModel:
    return TableStageModel(synthetic_arrays(n_stages=n_stages, **kw))


def test_cost_to_go_matches_forward_cost_and_gap_shrinks_with_the_grid():
    m = _synthetic(30)
    gaps = []
    for d_soc, d_p in ((0.001, 1000.0), (0.0005, 500.0), (0.00025, 250.0)):
        sol = solve(m, DPGrid(d_soc, 2.0, d_p))
        gaps.append(abs(sol.optimal_cost_grid - sol.forward_cost) / sol.forward_cost)
    assert max(gaps) < 0.01
    assert gaps[2] < gaps[0]


def test_forward_trajectory_respects_every_constraint_and_no_nan():
    m = _synthetic(80)
    sol = solve(m, DPGrid(0.002, 2.0, 2000.0))
    for arr in (sol.soc, sol.t_gen_c, sol.p_batt_w, sol.stage_cost):
        assert np.isfinite(arr).all()
    assert np.isfinite(sol.cost_to_go).all()
    assert (sol.soc >= m.soc_min - 1e-12).all() and (sol.soc <= m.soc_max + 1e-12).all()
    assert (sol.t_gen_c <= m.t_gen_max_c).all()
    assert m.soc_final_min <= sol.soc[-1] <= m.soc_final_max
    for k in range(m.n_stages):
        s = m.soc_side(sol.soc[k], sol.p_batt_w[k])
        g = m.temp_side(k, sol.t_gen_c[k], sol.p_batt_w[k])
        assert s.reason == 0 and g.reason == 0
        assert s.soc_next == pytest.approx(sol.soc[k + 1])
        assert g.t_next_c == pytest.approx(sol.t_gen_c[k + 1])


def test_solve_is_deterministic():
    m = _synthetic(40)
    a = solve(m, DPGrid(0.002, 3.0, 2000.0))
    b = solve(m, DPGrid(0.002, 3.0, 2000.0))
    assert np.array_equal(a.control_index, b.control_index)
    assert np.array_equal(a.cost_to_go, b.cost_to_go)


def test_load_above_what_genset_and_battery_give_is_refused_before_the_backward_pass():
    p = synthetic_arrays(n_stages=30)["p_req_w"].copy()
    p[7] = 400e3
    m = _synthetic(30, p_req_w=p)
    with pytest.raises(InfeasibleProblemError, match="stage 7") as err:
        solve(m, DPGrid(0.004, 5.0, 4000.0))
    assert err.value.stage == 7
    assert "P_GEN_HIGH" in str(err.value)


def test_unsustainable_window_is_refused_with_stage_and_constraint():
    arrays = synthetic_arrays(n_stages=20)
    arrays["soc_final_min"], arrays["soc_final_max"] = 0.75, 0.76
    m = TableStageModel(arrays)
    with pytest.raises(InfeasibleProblemError, match="stage") as err:
        solve(m, DPGrid(0.002, 5.0, 4000.0))
    assert "charge" in str(err.value)
    assert err.value.reason != "OK"


def test_a_grid_is_given_as_an_object_a_name_or_a_file(tmp_path):
    """``solve(model, "quick")`` is ``solve(model, load_grid("quick"))``; anything else is
    refused with what a grid may be."""
    from dp_benchmark.grid import load_grid
    from dp_benchmark.problem import PowertrainStageModel
    from exms_gym.powertrain import Powertrain

    model = PowertrainStageModel(Powertrain(objective="fuel"), np.full(30, 2.0e4))
    by_object = solve(model, load_grid("quick"))
    file = tmp_path / "grid.yaml"
    file.write_text("d_soc: 0.001\nd_temp_c: 2.0\nd_p_batt_w: 1000.0\n")
    for grid in ("quick", file, str(file)):
        again = solve(model, grid)
        assert again.forward_cost == by_object.forward_cost
        assert np.array_equal(again.p_batt_w, by_object.p_batt_w)
    with pytest.raises(TypeError, match="grid must be a DPGrid, GridAxes, or a grid's name"):
        solve(model, None)
