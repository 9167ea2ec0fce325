"""The two stage models against each other: the powertrain and its exported plain arrays.

:class:`~dp_benchmark.problem.TableStageModel` re-implements the stage from the arrays that
:func:`~dp_benchmark.export.problem_arrays` writes (OCV and R0 tables, current limits,
thermal constants, genset tables over node temperature × P_gen), independently of the
compiled powertrain. Both must describe the same problem: pointwise on a grid of states
and controls, and through the solver on a real mission.
"""

from __future__ import annotations

import numpy as np
import pytest

from dp_benchmark.export import problem_arrays
from dp_benchmark.grid import load_grid, make_axes
from dp_benchmark.problem import PowertrainStageModel, TableStageModel
from dp_benchmark.solver import solve
from exms_gym.reasons import Reason

N_STAGES = 600  # the first ten minutes of munson-slope (two solves in a few seconds)


def _models(cfg, maps, objective, costs, p_req_w, dt_s=1.0):
    from exms_gym.powertrain import Powertrain

    pt = Powertrain(cfg, objective=objective, costs=costs, maps=maps)
    pm = PowertrainStageModel(pt, p_req_w, dt_s)
    axes = make_axes(load_grid("quick"), pm)
    return pt, pm, TableStageModel(problem_arrays(pm, axes)), axes


@pytest.fixture(scope="module")
def munson_slope(cfg):
    from exms_gym.demand import compute_demand
    from exms_gym.missions import load_mission

    return compute_demand(load_mission("munson-slope"), cfg)


def test_exported_problem_solves_to_the_powertrain_optimum(cfg, maps, munson_slope):
    d = munson_slope
    _, pm, tm, axes = _models(cfg, maps, "fuel", "poly", d.p_req_w[:N_STAGES], d.dt_s)
    again = make_axes(load_grid("quick"), tm)
    for name in ("soc", "temp_c", "p_batt_w"):
        np.testing.assert_array_equal(getattr(again, name), getattr(axes, name))
    a = solve(pm, axes, store_policy=False)
    b = solve(tm, axes, store_policy=False)
    # the models differ only by the polynomial cost tabulated on the maps' P_gen axis
    # (see below, ~2e-7 of the cost): the optimum must not move by more than 0.05 %
    assert b.forward_cost == pytest.approx(a.forward_cost, rel=5e-4)
    assert b.optimal_cost_grid == pytest.approx(a.optimal_cost_grid, rel=5e-4)
    # near-ties may go the other way, so the trajectories need not be identical; their
    # end points lie within a tenth of a grid cell of each other
    assert abs(b.soc[-1] - a.soc[-1]) <= 0.1 * (axes.soc[1] - axes.soc[0])
    assert abs(b.t_gen_c.max() - a.t_gen_c.max()) <= 0.1 * (axes.temp_c[1] - axes.temp_c[0])
    for sol, m in ((a, pm), (b, tm)):
        assert m.soc_final_min <= sol.soc[-1] <= m.soc_final_max
        assert sol.t_gen_c.max() <= m.t_gen_max_c


def _second_difference_bound(table: np.ndarray) -> float:
    """Bound of the error of linear interpolation in P_gen between the table's points:
    max |f''|·h²/8, |f''|·h² read as the largest second difference along P_gen, doubled
    because f'' varies within a cell."""
    return 2.0 * float(np.abs(np.diff(table, 2, axis=1)).max()) / 8.0


@pytest.mark.parametrize("costs", ["poly", "table"])
@pytest.mark.parametrize("objective", ["fuel", "exergy_destruction", "heat_exergy"])
def test_soc_and_temp_sides_agree_pointwise(cfg, maps, objective, costs):
    # a demand sweep from regeneration to past P_gen,max, so that every genset branch
    # (brake, P_GEN_LOW, feasible, P_gen above the bound, T_GEN_HIGH) is met
    p_req = np.linspace(-80e3, 320e3, 41)
    pt, pm, tm, axes = _models(cfg, maps, objective, costs, p_req)
    rng = np.random.default_rng(0)
    soc = np.concatenate([axes.soc[::8], rng.uniform(pm.soc_min, pm.soc_max, 40)])
    lo, hi = axes.p_batt_w[0], axes.p_batt_w[-1]
    u = np.concatenate([axes.p_batt_w, rng.uniform(1.2 * lo, 1.2 * hi, 60)])
    temp = np.concatenate([axes.temp_c, rng.uniform(pm.t0_c, pm.t_gen_max_c + 5.0, 30)])

    a = pm.soc_side(soc[:, None], u[None, :])
    b = tm.soc_side(soc[:, None], u[None, :])
    # the same Eq. (5) on the same OCV and R0 tables: equal up to rounding (an SOC ulp
    # is 1e-16; 1e-12 is still far below a grid cell)
    np.testing.assert_allclose(b.soc_next, a.soc_next, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(b.reason, a.reason)
    assert {Reason.OK, Reason.CELL_CURRENT} <= set(np.unique(a.reason).tolist())

    codes: set[int] = set()
    c_max = float(np.abs(pt.cost_tables()["running_cost"]).max())
    # table costs: the same bilinear interpolation of the same table, equal up to
    # rounding; polynomial costs: the export tabulates the polynomial on the maps' P_gen
    # axis, so the table model adds linear interpolation's error between those points
    # (the T direction is linear between node temperatures in both)
    tol = 1e-12 * c_max
    if costs == "poly":
        tol = _second_difference_bound(pt.cost_tables()["running_cost"])
        assert tol < 1e-3 * c_max  # the bound itself is small
    for k in range(p_req.size):
        a = pm.temp_side(k, temp[:, None], u[None, :])
        b = tm.temp_side(k, temp[:, None], u[None, :])
        ok = a.reason == Reason.OK
        np.testing.assert_array_equal(b.reason == Reason.OK, ok)
        # the exported problem has one upper bound of P_gen: where the powertrain names
        # the engine's limit (below the generator's rating) the table model names P_gen's
        expected = np.where(a.reason == Reason.P_ENG_HIGH, Reason.P_GEN_HIGH, a.reason)
        np.testing.assert_array_equal(b.reason, expected)
        codes |= set(np.unique(a.reason).tolist())
        # the same Eq. (17) on the same generator-loss table: rounding only
        np.testing.assert_allclose(b.t_next_c, a.t_next_c, rtol=0, atol=1e-9)
        np.testing.assert_allclose(b.cost[ok], a.cost[ok], rtol=0, atol=tol)
    assert {
        Reason.OK, Reason.P_GEN_LOW, Reason.P_GEN_HIGH, Reason.P_ENG_HIGH, Reason.T_GEN_HIGH
    } <= codes  # fmt: skip
