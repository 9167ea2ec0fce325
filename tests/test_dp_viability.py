"""The viable T_gen bound of the backward pass and the forward pass that steers by it."""

from __future__ import annotations

import numpy as np
import pytest

from dp_benchmark.diagnostics import InfeasibleProblemError
from dp_benchmark.forward import forward_pass, viable_next
from dp_benchmark.grid import DPGrid
from dp_benchmark.problem import TableStageModel
from dp_benchmark.solver import solve
from dp_benchmark.synthetic import synthetic_arrays


def _peak_model(t_max_c: float = 45.0, peak_w: float = 200e3, start: int = 70, stop: int = 90):
    """60 kW with a peak the battery cannot carry alone (the cell current caps P_batt near
    64 kW), so the generator must enter the peak cool enough."""
    p = np.full(100, 60e3)
    p[start:stop] = peak_w
    arrays = synthetic_arrays(p_req_w=p)
    arrays["t_gen_max_c"] = t_max_c
    return TableStageModel(arrays)


@pytest.fixture(scope="module")
def solved():
    m = _peak_model()
    return m, solve(m, DPGrid(0.002, 2.0, 2000.0))


def test_viable_bound_binds_before_the_peak_and_is_the_limit_elsewhere(solved):
    m, sol = solved
    tv = sol.t_viable_c
    assert tv.shape == (m.n_stages + 1, sol.axes.soc.size + 1)
    assert np.isneginf(tv[:, -1]).all()  # padding row
    assert (tv[:, :-1] <= m.t_gen_max_c).all()
    i = int(np.argmin(np.abs(sol.axes.soc - m.soc_initial)))
    assert tv[-1, i] == m.t_gen_max_c
    # ahead of the peak the generator must be cooler than the limit, the more so the
    # longer the peak still lasts
    assert tv[70, i] < m.t_gen_max_c - 1.0
    assert tv[70, i] < tv[80, i] < tv[89, i] <= m.t_gen_max_c


def test_viable_bound_is_the_one_step_viability_law(solved):
    """Just below the bound some control keeps the next state within the next stage's
    bound; just above it none does (up to the bound's interpolation error)."""
    m, sol = solved
    tv, soc_ax, u = sol.t_viable_c, sol.axes.soc, sol.axes.p_batt_w
    checked = 0
    for k in (60, 70, 75, 80, 85):
        for i in range(int(sol.box[k, 0]), int(sol.box[k, 1]), 5):
            b = tv[k, i]
            if not (m.t0_c + 1.0 < b < m.t_gen_max_c - 0.1):
                continue
            best = []
            for t in (b - 0.05, b + 0.05):
                s = m.soc_side(np.full(u.size, soc_ax[i]), u)
                g = m.temp_side(k, np.full(u.size, t), u)
                ok = (s.reason == 0) & (g.reason == 0)
                margin = viable_next(tv[k + 1], soc_ax, s.soc_next, g.t_next_c)
                best.append(np.max(np.where(ok, margin, -np.inf)))
            assert best[0] >= -1e-3 and best[1] < 0.0, (k, i, b, best)
            checked += 1
    assert checked >= 10


def test_steering_leaves_an_unconstrained_forward_pass_unchanged(solved):
    m, sol = solved
    plain = forward_pass(m, sol.axes, sol.cost_to_go)
    assert np.array_equal(plain["control_index"], sol.control_index)
    assert plain["forward_cost"] == sol.forward_cost
    assert sol.backtracks == 0
    assert sol.t_gen_c.max() <= m.t_gen_max_c


def test_unavoidable_dead_end_is_reported_with_its_binding_constraint():
    # a 200 kW peak under a 33 °C limit: no path survives it
    m = _peak_model(t_max_c=33.0, start=60, stop=80)
    with pytest.raises(InfeasibleProblemError, match="T_GEN_HIGH") as err:
        solve(m, DPGrid(0.002, 2.0, 2000.0))
    assert err.value.reason == "T_GEN_HIGH"
    assert "backtracking" in str(err.value)
