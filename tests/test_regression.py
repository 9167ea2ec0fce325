"""Regression pins: the quick-grid DP on ``munson-slope`` and two environment rollouts.

The numbers are what this module's own path (solve, simulate, replay, roll out) gives, and
must not move: every figure the README and the report quote rests on them. They pin
behaviour, not truth — the physics is tested by its laws elsewhere — so a deliberate
change of the model updates them in the same commit, saying why (last: the light-load
fuel lifted to a published no-load fuel in the default, docs/modelling.md §6.12).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import exms_gym  # noqa: F401 - registers the environment
from dp_benchmark.grid import load_grid
from dp_benchmark.problem import PowertrainStageModel
from dp_benchmark.results import simulate
from dp_benchmark.solver import solve
from exms_gym.actions import replay_p_batt
from exms_gym.demand import compute_demand
from exms_gym.missions import load_mission
from exms_gym.powertrain import Powertrain

# relative tolerance: the same arithmetic in another order may move the last bits
RTOL = 1e-9

PINNED = {
    "fuel": {
        "fuel_kg": 1.9909307770733466, "x_dest_mj": 40.75527906676347,
        "x_heat_mj": 13.035698367232326, "soc_final": 0.5990231264965664,
        "t_gen_max_c": 29.190208578774655, "forward_cost": 1.9259500960696614,
    },
    "exergy_destruction": {
        "fuel_kg": 1.9797535413574414, "x_dest_mj": 40.538189648224936,
        "x_heat_mj": 12.978167476151638, "soc_final": 0.5990186623117045,
        "t_gen_max_c": 29.10304589190134, "forward_cost": 40064809.78964236,
    },
    "heat_exergy": {
        "fuel_kg": 2.3129064343505115, "x_dest_mj": 56.21673806079865,
        "x_heat_mj": 9.785704620348831, "soc_final": 0.5990206599154446,
        "t_gen_max_c": 30.2366070427881, "forward_cost": 9830540.98530263,
    },
}  # fmt: skip
# the fuel optimum replayed through the environment
PINNED_REPLAY = {"return": -192.83103624310738, "soc": 0.5990231264965664,
                 "cum_cost": 1.925950096069661}  # fmt: skip
# a fixed action sequence a_k = 0.6 sin(0.013 k) - 0.3 over the whole mission (heat exergy)
PINNED_ROLLOUT = {"steps": 1800, "return": -232.42376404819998, "soc": 0.8,
                  "t_gen_c": 31.68757816344171, "cum_cost": 14055443.761584383,
                  "cum_fuel_kg": 3.322755856222321}  # fmt: skip


@pytest.fixture(scope="module")
def demand(cfg):
    return compute_demand(load_mission("munson-slope"), cfg)


@pytest.fixture(scope="module")
def solved(cfg, demand):
    out = {}
    for obj in PINNED:
        pt = Powertrain(cfg, objective=obj)
        sol = solve(PowertrainStageModel(pt, demand.p_req_w, demand.dt_s), load_grid("quick"))
        out[obj] = (pt, sol, simulate(pt, demand, sol))
    return out


@pytest.mark.parametrize("objective", list(PINNED))
def test_quick_grid_dp_on_munson_slope_is_unchanged(solved, objective):
    _, sol, tr = solved[objective]
    got = {
        "fuel_kg": float(tr["fuel_g_s"].sum() * 1e-3),
        "x_dest_mj": float(tr["x_dest_genset_w"].sum() / 1e6),
        "x_heat_mj": float(tr["x_heat_genset_w"].sum() / 1e6),
        "soc_final": float(sol.soc[-1]),
        "t_gen_max_c": float(sol.t_gen_c.max()),
        "forward_cost": float(sol.forward_cost),
    }
    for key, want in PINNED[objective].items():
        assert got[key] == pytest.approx(want, rel=RTOL), key


def test_the_environment_replays_the_fuel_optimum_unchanged(solved):
    pt, sol, _ = solved["fuel"]
    env = gym.make("ExergyHEV-v0", objective="fuel", powertrain=pt)
    rep = replay_p_batt(env, sol.p_batt_w, seed=0)
    last = rep.infos[-1]
    assert rep.terminated and len(rep.infos) == sol.p_batt_w.size
    assert rep.total_reward == pytest.approx(PINNED_REPLAY["return"], rel=RTOL)
    assert last["soc"] == pytest.approx(PINNED_REPLAY["soc"], rel=RTOL)
    assert last["cum_cost"] == pytest.approx(PINNED_REPLAY["cum_cost"], rel=RTOL)
    # the DP's controls are feasible: the environment applies them as given
    applied = np.array([i["p_batt_w"] for i in rep.infos])
    np.testing.assert_array_equal(applied, sol.p_batt_w)


def test_a_fixed_action_rollout_is_unchanged():
    env = gym.make("ExergyHEV-v0", objective="heat_exergy")
    env.reset(seed=0)
    ret, k = 0.0, 0
    while True:
        a = np.array([np.sin(0.013 * k) * 0.6 - 0.3], np.float32)
        _, r, term, trunc, info = env.step(a)
        ret += r
        k += 1
        if term or trunc:
            break
    assert k == PINNED_ROLLOUT["steps"]
    assert ret == pytest.approx(PINNED_ROLLOUT["return"], rel=RTOL)
    for key in ("soc", "t_gen_c", "cum_cost", "cum_fuel_kg"):
        assert info[key] == pytest.approx(PINNED_ROLLOUT[key], rel=RTOL), key
