"""The DP on the real powertrain model: constraints on a short slice (fast); the paper's
orderings on whole shipped missions (slow)."""

from __future__ import annotations

import numpy as np
import pytest

from dp_benchmark.grid import DPGrid, load_grid
from dp_benchmark.problem import PowertrainStageModel
from dp_benchmark.solver import solve


def _setup(mission: str, objective: str, costs: str = "poly", n: int | None = None):
    from exms_gym.demand import compute_demand
    from exms_gym.missions import load_mission
    from exms_gym.powertrain import Powertrain

    pt = Powertrain(objective=objective, costs=costs)
    demand = compute_demand(load_mission(mission), pt.cfg)
    p = demand.p_req_w if n is None else demand.p_req_w[:n]
    return pt, demand, PowertrainStageModel(pt, p, demand.dt_s)


def test_short_slice_respects_the_model_constraints():
    from dp_benchmark.results import simulate

    pt, demand, model = _setup("munson-slope", "fuel", n=60)
    sol = solve(model, DPGrid(0.002, 5.0, 4000.0))
    traj = simulate(pt, demand, sol)  # raises if the model finds a control infeasible
    assert np.isfinite(traj.select_dtypes("number").to_numpy()).all()
    assert model.soc_final_min <= sol.soc[-1] <= model.soc_final_max
    assert (traj["t_gen_c"] <= pt.t_gen_max_c).all()
    assert (traj["p_gen_w"] >= pt.p_gen_min_w - 1e-6).all()
    assert (traj["p_gen_w"] <= pt.p_gen_max_w + 1e-6).all()


def _metrics(mission, objective, costs="poly"):
    from dp_benchmark.results import simulate

    pt, demand, model = _setup(mission, objective, costs)
    traj = simulate(pt, demand, solve(model, load_grid("quick")))
    return {
        "fuel": traj["fuel_g_s"].sum(),
        "exergy_destruction": np.abs(traj["x_dest_genset_w"]).sum(),
        "heat_exergy": np.abs(traj["x_heat_genset_w"]).sum(),
        "tv_p_gen": np.abs(np.diff(traj["p_gen_w"])).sum(),
    }


@pytest.mark.slow
@pytest.mark.parametrize("mission", ["munson", "munson-slope", "munson-slope-aux40"])
def test_each_strategy_is_best_on_its_own_metric(mission):
    res = {o: _metrics(mission, o) for o in ("fuel", "exergy_destruction", "heat_exergy")}
    for own in res:
        for other in res:
            assert res[own][own] <= res[other][own] * (1 + 1e-3)


@pytest.mark.slow
def test_table_costs_chatter_more_than_polynomials_on_munson():
    assert _metrics("munson", "fuel", "table")["tv_p_gen"] > _metrics("munson", "fuel")["tv_p_gen"]
