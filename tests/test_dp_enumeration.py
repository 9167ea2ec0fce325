"""The DP against exhaustive enumeration where transitions fall between grid points.

The problems: the synthetic 6-stage problem of :mod:`dp_benchmark.synthetic` with a
running cost made non-convex in P_gen (a ±30 % ripple of period 30 kW). SOC and T_gen
follow the model's continuous dynamics, so next states fall between grid points. The
true optimum V0 over the DP's own control set is found by enumerating every control
sequence (7^6 or 9^6 of them) along the continuous dynamics; no grid is involved.

What can be proven about the solver's two numbers, the interpolated cost-to-go J0 at the
initial state and the cost F of its forward pass (a path of the continuous model):

1. F >= V0: the forward pass applies controls of the same set to the continuous state and
   ends in the terminal window, so it is one of the enumerated sequences.
2. With J^I_k the bilinear interpolation of the stored cost-to-go, Jhat_k(x) = min_u
   c_k(x, u) dt + J^I_{k+1}(f_k(x, u)) one exact Bellman step from it, and the defect
   sigma_k(x) = Jhat_k(x) - J^I_k(x) (zero at grid states), the optimal sequence u*_k with
   states x*_k gives J^I_k(x*_k) <= c*_k dt + J^I_{k+1}(x*_{k+1}) - sigma_k(x*_k), and
   summing, J0 <= V0 + J^I_N(x*_N) - sum_k sigma_k(x*_k).
3. Hence |J0 - V0| and F - V0 are at most B = |F - J0| + max(0, J^I_N(x*_N) -
   sum_k sigma_k(x*_k)), which shrinks as the grid is refined.

J0 is no bound on V0 in either direction. It overshoots where the interpolation lies
above the exact step (negative defects, and a terminal penalty read from a neighbour
outside the window). It undershoots, by up to 3.5 % here, because J^I_{k+1} at a state
between grid points is the weighted mean of its neighbours' optimal costs, while the true
cost-to-go there can exceed every neighbour's: the neighbours' plans, sequences of
discrete controls, need not reach the terminal window from the state between them, and
where the best control switches between neighbours the cost-to-go has a concave kink
that the chord passes below. J0 is then the optimum of a relaxation (the state jumping to
a grid neighbour with the interpolation weights, the controller adapting to which one),
and can lie below the deterministic optimum; the DP then sees some control from x*_k as
cheaper than u*_k, and its forward pass pays for that (F > V0).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from dp_benchmark.grid import DPGrid, make_axes
from dp_benchmark.kernels import INFEASIBLE, WEIGHT_SNAP
from dp_benchmark.problem import TableStageModel
from dp_benchmark.solver import solve
from dp_benchmark.synthetic import synthetic_arrays

D_SOC = (5e-4, 2.5e-4, 1e-4, 5e-5)
D_TEMP_C = 2.0
# (seed, control step): one where F is 17-22 % above V0 on the coarse grids, one where J0
# undershoots V0 by 3.5 %, one where it overshoots by 2 %
CASES = [(0, 20e3), (2, 20e3), (1, 16e3)]


def _rippled(seed: int) -> TableStageModel:
    a = synthetic_arrays(n_stages=6, seed=seed)
    ripple = 1.0 + 0.3 * np.sin(2.0 * np.pi * a["p_gen_table_w"] / 30e3)
    a["running_cost"] = a["running_cost"] * ripple[None, :]
    return TableStageModel(a)


def _simulate(m, u, seq):
    """States and stage costs of control sequences (rows) along the continuous model."""
    seq = np.atleast_2d(seq)
    n = m.n_stages
    soc = np.empty((seq.shape[0], n + 1))
    temp = np.empty_like(soc)
    soc[:, 0], temp[:, 0] = m.soc_initial, m.t_gen_initial_c
    cost = np.empty((seq.shape[0], n))
    ok = np.ones(seq.shape[0], bool)
    for k in range(n):
        s = m.soc_side(soc[:, k], u[seq[:, k]])
        g = m.temp_side(k, temp[:, k], u[seq[:, k]])
        ok &= (s.reason == 0) & (g.reason == 0)
        soc[:, k + 1], temp[:, k + 1], cost[:, k] = s.soc_next, g.t_next_c, g.cost * m.dt_s
    ok &= (soc[:, -1] >= m.soc_final_min) & (soc[:, -1] <= m.soc_final_max)
    return soc, temp, cost, ok


def _enumerate(m, u):
    seq = np.array(list(itertools.product(range(u.size), repeat=m.n_stages)))
    soc, temp, cost, ok = _simulate(m, u, seq)
    total = np.where(ok, cost.sum(axis=1), np.inf)
    best = int(np.argmin(total))
    return float(total[best]), seq[best], soc[best], temp[best], cost[best]


def _coordinate(x, axis):
    """Lower index and weight on a uniform axis, snapped within WEIGHT_SNAP of a point
    (the solver's documented rule), and whether x lies on the axis."""
    f = (np.asarray(x, float) - axis[0]) / (axis[1] - axis[0])
    n = axis.size
    on = (f >= -WEIGHT_SNAP) & (f <= n - 1 + WEIGHT_SNAP)
    f = np.clip(f, 0.0, n - 1.0)
    i = np.floor(f)
    w = f - i
    up = w > 1.0 - WEIGHT_SNAP
    i = np.where(up, i + 1, i)
    w = np.where(up | (w < WEIGHT_SNAP), 0.0, w)
    top = i >= n - 1
    return np.where(top, n - 2, i).astype(int), np.where(top, 1.0, w), on


def _interpolate(j, axes, soc, temp):
    """Bilinear J at (soc, temp) in float64; inf off the grid or next to an infeasible state."""
    si, sw, s_on = _coordinate(soc, axes.soc)
    ti, tw, t_on = _coordinate(temp, axes.temp_c)
    jd = j.astype(np.float64)
    v = (1 - tw) * ((1 - sw) * jd[si, ti] + sw * jd[si + 1, ti]) + tw * (
        (1 - sw) * jd[si, ti + 1] + sw * jd[si + 1, ti + 1]
    )
    return np.where(s_on & t_on & (v < INFEASIBLE), v, np.inf)


def _bellman(m, axes, j_next, k, soc, temp, window: bool):
    """min_u c_k dt + J^I_{k+1}(f_k(x, u)) at states (soc, temp), and its argmin;
    ``window``: only controls ending in the terminal window (the forward pass's last stage)."""
    u = axes.p_batt_w[None, :]
    soc, temp = np.asarray(soc, float)[:, None], np.asarray(temp, float)[:, None]
    s = m.soc_side(soc, u)
    g = m.temp_side(k, temp, u)
    ok = (s.reason == 0) & (g.reason == 0)
    if window:
        ok &= (s.soc_next >= m.soc_final_min) & (s.soc_next <= m.soc_final_max)
    v = g.cost * m.dt_s + _interpolate(j_next, axes, s.soc_next, g.t_next_c)
    v = np.where(ok, v, np.inf)
    return v.min(axis=1), v.argmin(axis=1)


@pytest.fixture(scope="module", params=CASES, ids=lambda c: f"seed{c[0]}-dp{c[1] / 1e3:.0f}kW")
def case(request):
    seed, d_p = request.param
    m = _rippled(seed)
    axes = [make_axes(DPGrid(d, D_TEMP_C, d_p), m) for d in D_SOC]
    assert all(np.array_equal(a.p_batt_w, axes[0].p_batt_w) for a in axes)
    optimum = _enumerate(m, axes[0].p_batt_w)
    return m, axes, [solve(m, a) for a in axes], optimum


def test_forward_pass_is_a_feasible_path_never_cheaper_than_the_optimum(case):
    m, axes, sols, (v0, seq, *_) = case
    assert np.isfinite(v0) and v0 > 0
    for ax, sol in zip(axes, sols, strict=True):
        soc, temp, cost, ok = _simulate(m, ax.p_batt_w, sol.control_index)
        assert ok[0]  # feasible at every stage and inside the terminal window
        np.testing.assert_allclose(soc[0], sol.soc, rtol=0, atol=1e-12)
        np.testing.assert_allclose(temp[0], sol.t_gen_c, rtol=0, atol=1e-9)
        assert cost[0].sum() == pytest.approx(sol.forward_cost, rel=1e-12)
        assert sol.forward_cost >= v0 * (1 - 1e-12)
    # on the finest grid the forward pass finds the optimal sequence itself
    assert sols[-1].forward_cost == pytest.approx(v0, rel=1e-12)
    assert tuple(sols[-1].control_index) == tuple(seq)


@pytest.mark.parametrize("g", [0, len(D_SOC) - 1], ids=["coarsest", "finest"])
def test_backward_pass_is_the_bellman_step_at_every_grid_state(case, g):
    """Each stored J_k(x_i) is min_u c_k dt + J^I_{k+1}(f_k(x_i, u)), in float64 here."""
    m, axes, sols, _ = case
    ax, sol = axes[g], sols[g]
    for k in range(m.n_stages):
        i0, i1, j0, j1 = (int(v) for v in sol.box[k, :4])
        ss, tt = np.meshgrid(ax.soc[i0:i1], ax.temp_c[j0:j1], indexing="ij")
        want, _ = _bellman(m, ax, sol.cost_to_go[k + 1], k, ss.ravel(), tt.ravel(), False)
        want = want.reshape(ss.shape)
        got = sol.cost_to_go[k, i0:i1, j0:j1].astype(np.float64)
        solved = got < INFEASIBLE
        assert solved.any()
        assert np.array_equal(solved, np.isfinite(want)), k
        # float32 storage and the tie tolerance (4e-7 of the scale) bound the difference
        scale = np.max(np.abs(got[solved]))
        np.testing.assert_allclose(got[solved], want[solved], rtol=0, atol=2e-6 * scale)


def test_forward_pass_takes_the_best_control_under_the_interpolated_cost_to_go(case):
    m, axes, sols, _ = case
    n = m.n_stages
    for ax, sol in zip(axes, sols, strict=True):
        j = sol.cost_to_go
        for k in range(n):
            best, _ = _bellman(m, ax, j[k + 1], k, [sol.soc[k]], [sol.t_gen_c[k]], k == n - 1)
            taken = sol.stage_cost[k] + _interpolate(
                j[k + 1], ax, sol.soc[k + 1 : k + 2], sol.t_gen_c[k + 1 : k + 2]
            )
            assert taken[0] == pytest.approx(best[0], rel=1e-6), k


def test_j0_and_the_forward_cost_bracket_the_optimum_within_a_bound_that_shrinks(case):
    """The bounds of the module docstring, items 1-3, on every grid; B shrinks with it."""
    m, axes, sols, (v0, _, soc_opt, temp_opt, _) = case
    n = m.n_stages
    bounds = []
    for ax, sol in zip(axes, sols, strict=True):
        j = sol.cost_to_go
        interp_opt = np.array(
            [
                _interpolate(j[k], ax, soc_opt[k : k + 1], temp_opt[k : k + 1])[0]
                for k in range(n + 1)
            ]
        )
        step = np.array(
            [_bellman(m, ax, j[k + 1], k, [soc_opt[k]], [temp_opt[k]], k == n - 1)[0][0]
             for k in range(n)]
        )  # fmt: skip
        sigma = step - interp_opt[:n]
        assert interp_opt[0] == pytest.approx(sol.optimal_cost_grid, rel=1e-6)  # J0 = J^I_0(x0)
        j0, f = sol.optimal_cost_grid, sol.forward_cost
        tol = 1e-6 * v0
        assert v0 <= f + tol  # 1
        overshoot = interp_opt[n] - sigma.sum()
        assert j0 - v0 <= overshoot + tol  # 2
        b = abs(f - j0) + max(0.0, overshoot)  # 3
        assert abs(j0 - v0) <= b + tol and f - v0 <= b + tol
        bounds.append(b / v0)
    assert bounds[-1] < bounds[0] / 4
    assert bounds[-1] < 0.005


def test_j0_undershoots_the_optimum_on_coarse_grids_of_this_problem():
    """Seed 2, 20 kW controls: J0 lies 3.5, 3.2 and 1.5 % below V0 as d_soc goes from 5e-4
    to 1e-4 (docstring: the interpolated cost-to-go is a relaxation), and the forward pass,
    which follows it, pays 17 % more than V0; on the 5e-5 grid both meet V0."""
    m = _rippled(2)
    axes = [make_axes(DPGrid(d, D_TEMP_C, 20e3), m) for d in D_SOC]
    v0, *_ = _enumerate(m, axes[0].p_batt_w)
    gaps = []
    for ax in axes:
        sol = solve(m, ax)
        gaps.append(((sol.optimal_cost_grid - v0) / v0, (sol.forward_cost - v0) / v0))
    assert all(g[0] < -0.01 and g[1] > 0.1 for g in gaps[:3])
    assert abs(gaps[-1][0]) < 1e-5 and abs(gaps[-1][1]) < 1e-9
