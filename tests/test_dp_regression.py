"""Regressions of the DP solver: the T_gen limit must not erode the feasible set."""

from __future__ import annotations

import numpy as np
import pytest

from dp_benchmark.diagnostics import InfeasibleProblemError
from dp_benchmark.grid import DPGrid
from dp_benchmark.problem import TableStageModel
from dp_benchmark.solver import solve
from dp_benchmark.synthetic import synthetic_arrays


def _slow_heating(n_stages: int = 120, p_req_w: float = 60e3, t_max_c: float = 45.0):
    """A constant load that warms the generator by about 0.1 K per step (much less than
    one T cell): the genset alone carries it and stays below T_gen,max all mission long."""
    arrays = synthetic_arrays(p_req_w=np.full(n_stages, p_req_w))
    arrays["t_gen_max_c"] = t_max_c
    return TableStageModel(arrays)


def _genset_alone(m: TableStageModel) -> np.ndarray:
    """T_gen along the mission with P_batt = 0 (a feasible path, checked by the caller)."""
    t = [m.t_gen_initial_c]
    for k in range(m.n_stages):
        side = m.temp_side(k, np.array([t[-1]]), np.array([0.0]))
        assert side.reason[0] == 0
        t.append(float(side.t_next_c[0]))
    return np.array(t)


@pytest.mark.parametrize("d_temp_c", [2.0, 3.0])
def test_sub_cell_heating_near_the_limit_is_feasible(d_temp_c):
    m = _slow_heating()
    t_alone = _genset_alone(m)
    steps = np.diff(t_alone)
    assert (steps > 0).all() and steps.max() < 0.1 * d_temp_c  # sub-cell moves
    assert t_alone[-1] < m.t_gen_max_c  # feasible without the battery
    # a big-M that spreads one T cell per stage would make every state infeasible here
    assert m.n_stages * d_temp_c > m.t_gen_max_c - m.t0_c
    sol = solve(m, DPGrid(0.002, d_temp_c, 2000.0))
    assert m.soc_final_min <= sol.soc[-1] <= m.soc_final_max
    assert sol.t_gen_c.max() <= m.t_gen_max_c
    for k in range(m.n_stages):
        s = m.soc_side(sol.soc[k], sol.p_batt_w[k])
        g = m.temp_side(k, sol.t_gen_c[k], sol.p_batt_w[k])
        assert s.reason == 0 and g.reason == 0
    # the genset-alone path costs no more than the optimum, within the grid's error
    fuel_alone = sum(
        float(m.temp_side(k, np.array([t_alone[k]]), np.array([0.0])).cost[0])
        for k in range(m.n_stages)
    )
    assert sol.forward_cost <= fuel_alone * 1.01


def test_temperature_axis_covers_the_limit():
    m = _slow_heating(n_stages=5, t_max_c=44.0)
    sol = solve(m, DPGrid(0.004, 2.0, 4000.0))  # 25, 27, ..., 43, 45
    assert sol.axes.temp_c[-1] >= m.t_gen_max_c > sol.axes.temp_c[-2]


def test_thermally_infeasible_problem_names_the_binding_constraint():
    # a load that overheats the generator whatever the battery does
    m = _slow_heating(n_stages=300, p_req_w=150e3, t_max_c=32.0)
    with pytest.raises(InfeasibleProblemError) as err:
        solve(m, DPGrid(0.004, 1.0, 4000.0))
    assert "no binding constraint" not in str(err.value)
    assert err.value.reason == "T_GEN_HIGH"
    assert "T_GEN_HIGH" in str(err.value)
