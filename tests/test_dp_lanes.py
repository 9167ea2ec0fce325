"""The SIMD-lane stage kernel ("lanes") against the gather and stencil kernels: the same
cost-to-go and policy to the bit, on random stages (ties, infeasible rows and cells, rows
whose next SOC rows are not consecutive, boxes that cut blocks of lanes), through the
fallback to the gather kernel where a next temperature is a cell or more away, and on
whole solves (feasible and infeasible). The host kernels of the backward pass are checked
against plain numpy references of the same arithmetic."""

from __future__ import annotations

import numpy as np
import pytest

import dp_benchmark.backward as backward
from dp_benchmark.diagnostics import InfeasibleProblemError
from dp_benchmark.grid import DPGrid, load_grid, make_axes
from dp_benchmark.kernels import (
    BIG,
    INFEASIBLE,
    abs_max_feasible,
    axis_index_weight,
    extend_temp_kernel,
    stage_kernel,
    stage_kernel_stencil,
    stencil_coefficients,
    viable_temp_kernel,
)
from dp_benchmark.lanes import LANES, lane_coefficients, lane_tables, stage_lanes
from dp_benchmark.problem import TableStageModel
from dp_benchmark.solver import solve
from dp_benchmark.synthetic import synthetic_arrays
from dp_benchmark.tables import SocTables, soc_tables, temp_tables


def _random_stage(seed, n_s=77, n_t=23, n_u=40, jumps=0.0, ties=False):
    """One stage's tables in the kernels' format. SOC' = i − 0.37·u (+ jumps·noise) rows, off
    the grid infeasible; T' within a cell of T (off the axis infeasible, plus random
    infeasible pairs); J_{k+1} random with big-M cells. ``ties``: costs and J on a coarse
    lattice, so that many controls tie exactly."""
    rng = np.random.default_rng(seed)
    i = np.arange(n_s)[:, None]
    u = np.arange(n_u)[None, :]
    f = i - 0.37 * u + 8.0 + jumps * rng.normal(size=(n_s, n_u))
    idx, w, on = axis_index_weight(f, 0.0, 1.0, n_s)
    idx = np.where(on, idx, n_s).astype(np.int32)
    w = np.where(on, w, 0.0).astype(np.float32)
    st = SocTables(idx, w, f, np.where(on, 0, 3).astype(np.int8), np.zeros(n_s, np.int32),
                   np.zeros(n_s, np.int32))  # fmt: skip
    t_next = np.arange(n_t)[None, :] + rng.uniform(-0.95, 0.95, (n_u, n_t))
    t_idx, t_w, t_on = axis_index_weight(t_next, 0.0, 1.0, n_t)
    ok = t_on & (rng.random((n_u, n_t)) > 0.05)
    cost = rng.integers(0, 4, (n_u, n_t)) * 0.25 if ties else rng.uniform(0.0, 1.0, (n_u, n_t))
    t_cost = np.where(ok, cost, BIG).astype(np.float32)
    t_idx = np.where(ok, t_idx, 0).astype(np.int32)
    t_w = np.where(ok, t_w, 0.0).astype(np.float32)
    j = rng.integers(0, 3, (n_s + 2, n_t)) * 0.5 if ties else rng.uniform(0, 2, (n_s + 2, n_t))
    j = j.astype(np.float32)
    j[rng.random(j.shape) < 0.05] = BIG
    j[n_s:] = BIG
    # each row's control range: where SOC' is on the grid, a few rows empty
    any_on = on.any(axis=1)
    lo = np.where(any_on, on.argmax(axis=1), 0).astype(np.int32)
    hi = np.where(any_on, n_u - on[:, ::-1].argmax(axis=1), 0).astype(np.int32)
    empty = rng.random(n_s) < 0.05
    empty[[20, 41]] = True
    hi[empty] = lo[empty]
    return st, (t_idx, t_w, t_cost), j, lo, hi


def _run(kind, st, t_side, j, lo, hi, box, tol):
    n_s, n_t = j.shape[0] - 2, j.shape[1]
    out = np.full_like(j, 7.0)
    pol = np.full((n_s, n_t), 9, np.uint16)
    args = (j, st.s_idx, st.s_w, lo, hi)
    tol = np.float32(tol)
    if kind == "gather":
        ev = stage_kernel(*args, *t_side, *box, tol, out, pol)
    elif kind == "stencil":
        coef = stencil_coefficients(*t_side)
        ev = stage_kernel_stencil(*args, coef, *box, tol, 4, out, pol)
    else:
        coef = lane_coefficients(*t_side)
        assert coef is not None
        ev = stage_lanes(j, st.s_idx, lane_tables(st), lo, hi, coef, *box, tol, out, pol)
    return out, pol, int(ev)


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("jumps", [0.0, 0.6])
@pytest.mark.parametrize("ties", [False, True])
def test_lanes_equal_the_gather_and_stencil_kernels_to_the_bit(seed, jumps, ties):
    st, t_side, j, lo, hi = _random_stage(seed, jumps=jumps, ties=ties)
    n_s, n_t = j.shape[0] - 2, j.shape[1]
    # boxes that cut blocks of lanes and the T axis; tolerances 0 and one that joins ties
    for box, tol in (((0, n_s, 0, n_t), 0.0), ((5, n_s - 9, 3, n_t - 2), 0.3), ((17, 18, 0, 1), 0)):
        ref = _run("gather", st, t_side, j, lo, hi, box, tol)
        feasible = ref[0][box[0] : box[1], box[2] : box[3]] < INFEASIBLE
        assert feasible.any()
        for kind in ("stencil", "lanes"):
            out, pol, ev = _run(kind, st, t_side, j, lo, hi, box, tol)
            assert ev == ref[2]
            np.testing.assert_array_equal(out, ref[0])
            np.testing.assert_array_equal(pol, ref[1])
    if ties:  # the lowest index among exact ties: some state has a tie the rule decides
        assert (ref[1][ref[0][:n_s] < INFEASIBLE] > 0).any()


def test_the_random_stages_exercise_both_paths_and_infeasible_rows():
    for jumps in (0.0, 0.6):
        st, _, j, lo, hi = _random_stage(0, jumps=jumps)
        first = lane_tables(st).first
        u = np.arange(first.shape[1])
        used = np.zeros_like(first, bool)  # (block, control) pairs the kernel visits
        for b in range(first.shape[0]):
            rows = slice(b * LANES, (b + 1) * LANES)
            has = hi[rows] > lo[rows]
            if has.any():
                used[b] = (u >= lo[rows][has].min()) & (u < hi[rows][has].max())
        consecutive = (first[used] >= 0).mean()
        if jumps:
            assert consecutive < 0.5
        else:
            assert 0.5 < consecutive < 1.0
        assert (hi <= lo).any()  # rows without a control


def test_lane_coefficients_refuse_a_move_of_a_cell_or_more():
    _, (t_idx, t_w, t_cost), _, _, _ = _random_stage(0)
    assert lane_coefficients(t_idx, t_w, t_cost) is not None
    far = t_idx.copy()
    feasible = np.argwhere(t_cost[:, 2:-2] < INFEASIBLE)[0] + (0, 2)
    far[tuple(feasible)] -= 2  # two cells below
    assert lane_coefficients(far, t_w, t_cost) is None
    # an infeasible pair may have any index: it is read with weight 0
    t_cost_off = t_cost.copy()
    t_cost_off[tuple(feasible)] = BIG
    assert lane_coefficients(far, t_w, t_cost_off) is not None


def _fast_heating():
    """A small generator heat capacity on a fine T grid: at some stages a next temperature
    is more than a cell away (the gather kernel runs), at others not (the lane kernel)."""
    rng = np.random.default_rng(3)
    p = np.where(rng.random(20) < 0.5, 15e3, 65e3)
    arrays = synthetic_arrays(p_req_w=p)
    arrays["t_gen_max_c"] = 40.0
    return TableStageModel(arrays), DPGrid(0.004, 0.2, 3000.0)


def test_stages_out_of_the_one_cell_condition_fall_back_to_the_gather_kernel(monkeypatch):
    m, grid = _fast_heating()
    axes = make_axes(grid, m)
    lanes_apply = []
    for k in range(m.n_stages):
        tt = temp_tables(m, axes, k, 1.0)
        lanes_apply.append(lane_coefficients(tt.t_idx, tt.t_w, tt.t_cost) is not None)
    assert any(lanes_apply) and not all(lanes_apply)
    calls = []

    def counted(*args, **kw):
        calls.append(1)
        return stage_lanes(*args, **kw)

    monkeypatch.setattr(backward, "stage_lanes", counted)
    got = solve(m, axes, kernel="lanes")
    assert len(calls) == sum(lanes_apply)
    want = solve(m, axes, kernel="fused")
    for key in ("cost_to_go", "policy", "t_viable_c", "p_batt_w", "soc", "t_gen_c"):
        np.testing.assert_array_equal(getattr(got, key), getattr(want, key), err_msg=key)


def test_a_grid_where_every_move_is_a_whole_cell_runs_the_gather_kernel_only(monkeypatch):
    from tests.test_dp_solver import OnGridModel, _axes, _enumerate

    monkeypatch.setattr(backward, "stage_lanes", lambda *a, **k: pytest.fail("lanes ran"))
    m = OnGridModel(n_stages=5, seed=1)
    cost, seq = _enumerate(m)
    sol = solve(m, _axes(m), kernel="lanes")
    assert sol.forward_cost == pytest.approx(cost, rel=1e-9)
    assert tuple(sol.control_index) == seq


def test_whole_solves_equal_the_stencil_kernel_and_refuse_alike():
    m = TableStageModel(synthetic_arrays(n_stages=40, seed=5))
    grid = DPGrid(0.002, 2.0, 2000.0)
    a, b = solve(m, grid, kernel="lanes"), solve(m, grid, kernel="numba")
    for key in ("cost_to_go", "policy", "t_viable_c", "p_batt_w", "stage_cost"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key), err_msg=key)
    assert a.evaluations == b.evaluations and a.kernel == "lanes"
    # a load that overheats the generator whatever the battery does: the same refusal
    arrays = synthetic_arrays(p_req_w=np.full(300, 150e3))
    arrays["t_gen_max_c"] = 32.0
    hot = TableStageModel(arrays)
    verdicts = []
    for kernel in ("lanes", "numba"):
        with pytest.raises(InfeasibleProblemError) as err:
            solve(hot, DPGrid(0.004, 1.0, 4000.0), kernel=kernel)
        verdicts.append((str(err.value), err.value.stage, err.value.reason))
    assert verdicts[0] == verdicts[1]


@pytest.mark.parametrize(("mission", "objective"), [("munson", "heat_exergy")])
def test_quick_grid_solve_equals_the_stencil_kernel(mission, objective):
    """One of the nine quick-grid (mission, objective) pairs (``make bench`` checks all
    nine; test_regression pins munson-slope on every objective with the default kernel)."""
    from benchmarks.bench_dp import _model

    _, _, model = _model(mission, objective)
    a = solve(model, load_grid("quick"), kernel="lanes")
    b = solve(model, load_grid("quick"), kernel="numba")
    for key in ("cost_to_go", "policy", "t_viable_c", "p_batt_w"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key), err_msg=key)
    assert a.forward_cost == b.forward_cost


def _extend_temp_numpy(j, temp, i0, i1, slope):
    """The T_gen penalty's extension written with numpy (the backward pass's former code)."""
    blk = j[i0:i1]
    ok = blk < INFEASIBLE
    r = np.flatnonzero(ok.any(axis=1) & ~ok.all(axis=1))
    n_t = blk.shape[1]
    first = ok[r].argmax(axis=1)
    last = n_t - 1 - ok[r, ::-1].argmax(axis=1)
    sub = blk[r]
    j_first = sub[np.arange(r.size), first][:, None].astype(np.float64)
    j_last = sub[np.arange(r.size), last][:, None].astype(np.float64)
    hi = np.minimum(j_last + slope * (temp[None, :] - temp[last][:, None]), BIG)
    lo = np.minimum(j_first + slope * (temp[first][:, None] - temp[None, :]), BIG)
    sub = np.where(temp[None, :] > temp[last][:, None], hi,
                   np.where(temp[None, :] < temp[first][:, None], lo, sub))  # fmt: skip
    blk[r] = sub.astype(blk.dtype)


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_host_kernels_equal_their_numpy_form(dtype):
    rng = np.random.default_rng(2)
    j = rng.uniform(-1.0, 3.0, (30, 17)).astype(dtype)
    j[rng.random(j.shape) < 0.3] = BIG
    j[4] = BIG  # a row with no feasible cell
    temp = np.linspace(25.0, 57.0, 17)
    a, b = j.copy(), j.copy()
    extend_temp_kernel(a, temp, 2, 27, 1e4)
    _extend_temp_numpy(b, temp, 2, 27, 1e4)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, j) and (a[4] == BIG).all() and (a[27:] == j[27:]).all()
    feasible = j[j < INFEASIBLE]
    assert abs_max_feasible(j) == float(np.max(np.abs(feasible)))
    assert abs_max_feasible(np.full((3, 3), BIG, dtype)) == 0.0


def _viable_reference(tv_next, st, lo, hi, t_next, temp, t_max):
    """The viable bound with every control, in increasing order (plain Python)."""
    n_s = tv_next.size - 1
    out = np.full(n_s + 1, -np.inf)
    for i in range(n_s):
        best = -np.inf
        for u in range(lo[i], hi[i]):
            si, w = st.s_idx[i, u], float(st.s_w[i, u])  # float64 arithmetic, as compiled
            if si >= n_s:
                continue
            b = tv_next[si]
            if w > 0.0:
                b1 = tv_next[si + 1]
                b = (1.0 - w) * b + w * b1 if b1 > -np.inf and b > -np.inf else max(b, b1)
            if b == -np.inf:
                continue
            col = t_next[u]
            below = np.flatnonzero(col <= b)
            if below.size == 0:
                continue
            k = below[-1]
            t_star = temp[k]
            if k + 1 < temp.size and np.isfinite(col[k + 1]) and col[k + 1] > col[k]:
                frac = (b - col[k]) / (col[k + 1] - col[k])
                t_star = temp[k] + min(max(frac, 0.0), 1.0) * (temp[k + 1] - temp[k])
            best = max(best, min(t_star, t_max))
        out[i] = best
    return out


def test_viable_bound_stops_at_the_limit_with_the_same_maximum():
    m = TableStageModel(synthetic_arrays(p_req_w=np.full(3, 120e3)))
    axes = make_axes(DPGrid(0.01, 5.0, 5000.0), m)
    st = soc_tables(m, axes)
    tt = temp_tables(m, axes, 0, 1.0)
    n_s = axes.shape[0]
    lo = np.maximum(st.u_lo, tt.u_first).astype(np.int32)
    hi = np.maximum(np.minimum(st.u_hi, tt.u_last), lo).astype(np.int32)
    rng = np.random.default_rng(0)
    for tv_next in (np.full(n_s + 1, m.t_gen_max_c), rng.uniform(60.0, 131.0, n_s + 1)):
        tv_next[-1] = -np.inf
        tv_next[:3] = -np.inf
        out = np.full(n_s + 1, -np.inf)
        viable_temp_kernel(tv_next, st.s_idx, st.s_w, lo, hi, tt.t_next_c, axes.temp_c,
                           m.t_gen_max_c, 0, n_s, out)  # fmt: skip
        ref = _viable_reference(tv_next, st, lo, hi, tt.t_next_c, axes.temp_c, m.t_gen_max_c)
        np.testing.assert_array_equal(out, ref)
        assert np.isfinite(ref).any() and (ref < m.t_gen_max_c).any()
