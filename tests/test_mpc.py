"""Model-predictive control: the receding-horizon DP against the offline DP, the constraints
of Eq. (18) on every Munson mission, the seeded noisy preview, and bad settings refused.

Missions are short (a 60 s cycle; the first 300 s of each Munson mission) so that the
file runs in well under a minute; the full missions are measured by
``exms evaluate --policies dp,mpc,mpc_dp`` (see docs/modelling.md §10.8).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from agents.policies.interface import PolicyError, PolicyInput
from agents.policies.mpc import MPC, DPTerminalMPC, load_mpc_settings, make_mpc
from agents.policies.rollout import make_env, simulate
from dp_benchmark.grid import DPGrid
from exms_gym.env_missions import load_demand
from exms_gym.powertrain import Powertrain
from exms_gym.soc_correction import SocCorrection

MUNSON = ("munson", "munson-slope", "munson-slope-aux40")
#: a coarse grid for the tests of the horizon's schedule
COARSE = DPGrid(0.002, 5.0, 2000.0, name="coarse")


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    from exms_gym.missions import load_mission

    out = tmp_path_factory.mktemp("mpc")
    t = np.arange(61.0)
    v = 10.0 * np.clip(np.minimum(t / 15.0, (60.0 - t) / 15.0), 0.0, 1.0)
    pd.DataFrame({"time_s": t, "speed_mps": v, "grade": 0.03 * np.sin(t / 10.0)}).to_csv(
        out / "short.csv", index=False
    )
    for name in MUNSON:  # the first 300 s of each Munson mission, its auxiliary load kept
        m = load_mission(name)
        cols = {"time_s": m.time_s, "speed_mps": m.speed_mps, "grade": m.grade,
                "aux_power_w": m.aux_power_w}  # fmt: skip
        pd.DataFrame({k: np.asarray(c)[:301] for k, c in cols.items()}).to_csv(
            out / f"{name}-300.csv", index=False
        )
        if name == "munson-slope-aux40":  # its 150 s up to the first peak of 127 kW
            piece = {k: np.asarray(c)[150:301] for k, c in cols.items()}
            piece["time_s"] = piece["time_s"] - piece["time_s"][0]
            pd.DataFrame(piece).to_csv(out / "peak.csv", index=False)
    return out


@pytest.fixture(scope="module")
def fuel():
    return Powertrain(objective="fuel")


def _corrected(pt, tr) -> float:
    return float(SocCorrection.from_powertrain(pt).corrected(tr.objective_value, tr.soc_final,
                                                              tr.soc[0]))  # fmt: skip


def test_a_whole_mission_horizon_on_the_dps_grid_reproduces_the_dp(folder, fuel):
    from dp_benchmark.grid import load_grid
    from dp_benchmark.problem import PowertrainStageModel
    from dp_benchmark.solver import solve

    mission = str(folder / "short.csv")
    p_req = load_demand(mission, fuel.cfg, None)[1]
    n = p_req.size
    quick = load_grid("quick")
    sol = solve(PowertrainStageModel(fuel, p_req), quick, store_policy=False)
    # the grid's error: both the DP's costs lie within B = |F - J0| of the continuous
    # optimum (dp_benchmark.solver), and so does any near-optimal feasible path on this grid
    grid_error = abs(sol.forward_cost - sol.optimal_cost_grid)
    assert 0.0 < grid_error < 0.02 * sol.forward_cost
    whole = {"horizon_s": n, "fine_s": n, "block_s": 1, "grid": quick}
    # over the whole mission mpc_dp re-solves the DP of the rest of the mission at every
    # step from the true state (terminal cost: the DP's own J_N); its boxes differ from the
    # DP's (the states reachable from the present one, their edges extended; the DP's
    # those reachable from the start that reach the terminal window, the rest extended),
    # so its cost-to-go does too, within the grid's error
    env = make_env(fuel, mission)
    tr = simulate(DPTerminalMPC(fuel, p_req, sol, **whole), env)
    assert tr.extra["unsustainable_steps"] == 0
    assert abs(tr.soc_final - fuel.soc_initial) <= fuel.soc_final_tolerance + 1e-9
    assert abs(tr.objective_value - sol.forward_cost) <= grid_error
    # mpc (the SOC correction's price at the end) solves the free-end problem of which the
    # DP's path is one solution: its corrected cost is at most the DP's, up to the error
    mpc = simulate(MPC(fuel, p_req, **whole), env)
    corr = SocCorrection.from_powertrain(fuel)
    dp_corrected = float(corr.corrected(sol.forward_cost, sol.soc[-1], sol.soc[0]))
    assert _corrected(fuel, mpc) <= dp_corrected + grid_error
    assert mpc.extra["unsustainable_steps"] == 0


def _run(pol, env):
    """One episode, every step's ``info`` kept."""
    u = env.unwrapped
    obs, info = env.reset()
    pol.reset()
    infos, soc, tg = [], info["soc"], info["t_gen_c"]
    for k in range(int(u.core.mission_steps[0])):
        a = pol.act(PolicyInput(k, float(k), soc, tg, u.p_req_w, 1.0, obs))
        assert a.shape == (1,) and -1.0 <= float(a[0]) <= 1.0
        obs, _, terminated, _, info = env.step(a)
        infos.append(info)
        soc, tg = info["soc"], info["t_gen_c"]
        if terminated:
            break
    return infos


def _check_constraints(pt, pol, infos):
    for k, info in enumerate(infos):
        # the applied step met every constraint of Eq. (18) (reason OK, sustainable) ...
        assert info["reason"] == 0 and info["sustainable"] == 1.0, (k, info["constraint_code"])
        assert pt.soc_min - 1e-9 <= info["soc"] <= pt.soc_max + 1e-9, k
        assert info["t_gen_c"] <= pt.t_gen_max_c + 1e-9, k
        # ... as commanded: the environment moved the command only in a regeneration the
        # battery cannot take, where the genset idles and the brakes take the surplus
        if abs(info["p_batt_clip_w"]) > 1.0:
            assert info["p_req_w"] < 0.0 and info["p_gen_cmd_w"] <= pt.p_gen_min_w + 1e-3, k
    assert pol.diagnostics["fallbacks"] == 0


def test_the_plan_charges_ahead_of_a_peak_the_genset_alone_cannot_meet(tmp_path, fuel):
    """UDDS, its first 300 s: at 194 s a demand of 295 kW, 58 kW above P_gen,max, which the
    pack's discharge limit covers on the 1 kW battery-power grid only from SOC 0.668 up
    (the limit rises by about 0.23 kW per 0.01 of SOC). Averaged over its 20 s block
    the peak is not seen; the block's SOC floor makes the plan charge ahead of it, so no
    step falls short (without the floor, the horizon from 184 s on had no feasible plan,
    was halved past the peak, and the peak found the pack at 0.647)."""
    from exms_gym.missions import load_mission

    m = load_mission("udds")
    cols = {"time_s": m.time_s, "speed_mps": m.speed_mps, "grade": m.grade}
    path = tmp_path / "udds-300.csv"
    pd.DataFrame({k: np.asarray(c)[:301] for k, c in cols.items()}).to_csv(path, index=False)
    pol = make_mpc("mpc", str(path), "fuel", pt=fuel)
    infos = _run(pol, make_env(fuel, str(path)))
    peak = int(np.argmax([i["p_req_w"] for i in infos]))
    assert infos[peak]["p_req_w"] > fuel.p_gen_max_w + 50e3  # the peak is there
    _check_constraints(fuel, pol, infos)
    assert pol.diagnostics["short_plans"] == 0 and pol.diagnostics["not_viable"] == 0
    # one block has a floor, the peak's: a row whose discharge limit meets the peak on the
    # grid (above the least such row by what the step before the peak, 282 kW, takes out)
    dp = pol.dp
    assert dp.mission is not None
    floors = dp.mission.soc_floor
    assert np.count_nonzero(floors) == 1
    b = int(np.argmax(floors))
    assert dp.offset + b * dp.block <= peak < dp.offset + (b + 1) * dp.block
    u = dp.axes.p_batt_w
    need_u = u[np.searchsorted(u, infos[peak]["p_req_w"] - fuel.p_gen_max_w)]
    least = int(np.searchsorted(np.maximum.accumulate(dp.p_batt_hi_w), need_u))
    assert floors[b] > least and dp.p_batt_hi_w[floors[b]] >= need_u


@pytest.mark.parametrize("mission", MUNSON)
def test_a_short_horizon_meets_every_constraint_on_every_munson_mission(folder, fuel, mission):
    path = str(folder / f"{mission}-300.csv")
    pol = make_mpc("mpc", path, "fuel", pt=fuel, horizon_s=10, fine_s=10)
    _check_constraints(fuel, pol, _run(pol, make_env(fuel, path)))


@pytest.mark.parametrize("objective", ["fuel", "heat_exergy"])
def test_the_default_horizon_keeps_t_gen_max_from_a_hot_start(folder, objective):
    # the generator starts 4 K below T_gen,max, 100 s before a demand of 127 kW that the
    # pack alone cannot meet for long: the default horizon sees it coming and keeps every
    # step's next state within the horizon's viable T_gen bound (a 20 s horizon does not:
    # at T_gen,max the peak leaves no feasible command)
    pt = Powertrain(objective=objective)
    path = str(folder / "peak.csv")
    pol = make_mpc("mpc", path, objective, pt=pt)
    infos = _run(pol, make_env(pt, path, t_gen_initial_c=126.0))
    _check_constraints(pt, pol, infos)
    assert pol.diagnostics["not_viable"] == 0
    assert max(i["t_gen_c"] for i in infos) > 126.0


@pytest.mark.parametrize("mission", MUNSON)
@pytest.mark.parametrize("objective", ["exergy_destruction", "heat_exergy"])
def test_the_default_controller_ends_in_the_charge_window(folder, mission, objective):
    """The deficit priced, a surplus not credited, the band narrowing to the window at the
    mission's end: charge-sustaining on its own (a surplus credited at the genset's best
    rate ended munson-slope with a fuller pack on exergy destruction, and the deficit's
    low price with an emptier one on heat exergy; a band wider than the pack lets it
    empty, test_a_short_horizon_keeps_soc_min_from_an_empty_start)."""
    pt = Powertrain(objective=objective)
    path = str(folder / f"{mission}-300.csv")
    pol = make_mpc("mpc", path, objective, pt=pt)
    infos = _run(pol, make_env(pt, path))
    _check_constraints(pt, pol, infos)
    assert abs(infos[-1]["soc"] - pt.soc_initial) <= pt.soc_final_tolerance + 2e-4


def test_a_short_horizon_keeps_soc_min_from_an_empty_start(folder):
    # under the Seiliger trace (m_atv-seiliger) the battery's charge is worth less on heat
    # exergy than the genset's light-load running cost: with a charge band wider than the
    # pack, the controller empties it down to SOC_min, and no further (the first-law
    # cycle's light load is cheap enough that it does not)
    from exms_gym.profiles import load_vehicle

    pt = Powertrain(load_vehicle("m_atv-seiliger").cfg, objective="heat_exergy")
    path = str(folder / "munson-300.csv")
    pol = make_mpc("mpc", path, "heat_exergy", pt=pt, horizon_s=10, fine_s=10, recovery_w=1e9)
    infos = _run(pol, make_env(pt, path, soc_initial=0.41))
    _check_constraints(pt, pol, infos)
    assert min(i["soc"] for i in infos) < pt.soc_min + 1e-3  # it did bind


def test_the_noisy_preview_is_seeded_and_grows_with_the_look_ahead(folder, fuel):
    path = str(folder / "short.csv")
    p_req = load_demand(path, fuel.cfg, None)[1]
    env = make_env(fuel, path)
    kw = {"horizon_s": 20, "fine_s": 20, "noise": 0.3}
    a = simulate(MPC(fuel, p_req, seed=1, **kw), env).action
    b = simulate(MPC(fuel, p_req, seed=1, **kw), env).action
    np.testing.assert_array_equal(a, b)
    one, two = MPC(fuel, p_req, seed=1, **kw), MPC(fuel, p_req, seed=2, **kw)
    p1, p2 = one.preview(10, 20), two.preview(10, 20)
    assert p1[0] == p2[0] == p_req[10]  # the present demand is known exactly
    assert not np.array_equal(p1[1:], p2[1:])
    one.reset(seed=2)  # reset's seed replaces the constructor's
    np.testing.assert_array_equal(one.preview(10, 20), p2)
    np.testing.assert_array_equal(MPC(fuel, p_req, horizon_s=20).preview(10, 20), p_req[10:30])
    # the relative error: zero-mean Gaussian of std noise * t / noise_at_s (60 s), its
    # look-aheads correlated as a random walk's, sqrt(i / j)
    pol = MPC(fuel, np.full(40, 20e3), horizon_s=40, noise=0.3, seed=0)
    err = np.array([pol.preview(0, 40) / 20e3 - 1.0 for _ in range(4000)])
    want = 0.3 * np.arange(40) / 60.0
    np.testing.assert_allclose(err.std(axis=0)[1:], want[1:], rtol=0.08)
    assert np.all(np.abs(err.mean(axis=0)[1:]) < 4 * want[1:] / math.sqrt(4000))
    corr = np.corrcoef(err[:, 1:].T)
    for i, j in ((1, 4), (10, 39), (38, 39)):
        assert corr[i - 1, j - 1] == pytest.approx(math.sqrt(i / j), abs=0.05)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"horizon_s": 0}, "horizon_s must be a positive"),
    ({"horizon_s": -30}, "horizon_s must be a positive"),
    ({"horizon_s": 2.5}, "not a whole number of 1.0 s steps"),
    ({"horizon_s": float("nan")}, "horizon_s must be a positive"),
    ({"horizon_s": True}, "horizon_s must be a positive"),
    ({"horizon_s": "30"}, "horizon_s must be a positive"),
    ({"fine_s": 0.5}, "fine_s"),
    ({"block_s": 1.5}, "block_s = 1.5 s is not a whole number"),
    ({"noise": -0.1}, "noise must be a finite number >= 0"),
    ({"noise": float("inf")}, "noise must be a finite number >= 0"),
    ({"noise_at_s": 0}, "noise_at_s must be a positive"),
    ({"recovery_w": -1.0}, "recovery_w must be a finite power >= 0"),
    ({"recovery_w": float("nan")}, "recovery_w must be a finite power >= 0"),
])  # fmt: skip
def test_bad_settings_are_refused(fuel, kwargs, match):
    with pytest.raises(PolicyError, match=match):
        MPC(fuel, np.full(60, 10e3), **kwargs)


def test_bad_names_objectives_and_config_files_are_refused(folder, fuel, tmp_path):
    path = str(folder / "short.csv")
    with pytest.raises(PolicyError, match="objective: unknown objective 'nope'"):
        make_mpc("mpc", path, "nope")
    with pytest.raises(PolicyError, match="not the powertrain's 'fuel'"):
        make_mpc("mpc", path, "heat_exergy", pt=fuel)
    with pytest.raises(PolicyError, match="'mpc_x' is not an MPC policy"):
        make_mpc("mpc_x", path, "fuel", pt=fuel)
    bad = tmp_path / "mpc.yaml"
    bad.write_text("horizon_s: {value: 30}\n")
    with pytest.raises(PolicyError, match="horizon_s must be a mapping with a value and a source"):
        load_mpc_settings(bad)
    mpc = MPC(fuel, np.full(60, 10e3), horizon_s=10)
    with pytest.raises(PolicyError, match="not the mission it was built for"):
        mpc.act(PolicyInput(0, 0.0, 0.6, 25.0, 55e3))


def test_the_shipped_settings_load_with_a_source_each():
    s = load_mpc_settings()
    assert s["horizon_s"] > 0 and s["noise"] == 0.0 and s["fine_s"] <= s["horizon_s"]
    assert s["grid"].d_soc > 0


def test_evaluate_runs_both_and_names_the_offline_bound(folder, monkeypatch):
    from agents.evaluate import evaluate

    monkeypatch.setattr("agents.evaluate_runs._cache_dir", lambda: folder / "cache" / "dp")
    df = evaluate(["dp", "mpc", "mpc_dp"], [str(folder / "short.csv")],
                  ["fuel", "fuel=1,heat_exergy=0.5"], folder / "eval", figures=False,
                  progress=False)  # fmt: skip
    assert set(df.policy) == {"dp", "mpc", "mpc_dp (offline DP terminal)"}
    assert set(df[~df.online.astype(bool)].policy) == {"dp", "mpc_dp (offline DP terminal)"}
    assert len(df) == 6 and df.gap_to_dp_pct.notna().all() and (df.infeasible_steps == 0).all()
    # the offline bound over a mission shorter than its horizon is the DP re-solved at every
    # step: within the grid's error of the DP (see the first test)
    from dp_benchmark.grid import load_grid
    from dp_benchmark.problem import PowertrainStageModel
    from dp_benchmark.solver import solve

    for objective in ("fuel", "fuel=1,heat_exergy=0.5"):
        pt = Powertrain(objective=objective)
        p_req = load_demand(str(folder / "short.csv"), pt.cfg, None)[1]
        sol = solve(PowertrainStageModel(pt, p_req), load_grid("quick"), store_policy=False)
        error_pct = 100 * abs(sol.forward_cost - sol.optimal_cost_grid) / sol.forward_cost
        row = df[(df.policy == "mpc_dp (offline DP terminal)") & (df.objective == objective)]
        assert abs(float(row.gap_to_dp_pct.iloc[0])) <= error_pct
    pol = make_mpc("mpc_dp", str(folder / "short.csv"), "fuel")
    assert pol.describe()["online"] is False and "not an online result" in pol.describe()["note"]
    assert make_mpc("mpc", str(folder / "short.csv"), "fuel").describe()["online"] is True


def test_the_schedule_ends_on_whole_blocks_and_its_last_block_at_the_missions_end(fuel):
    from agents.policies.horizon import HorizonDP

    # 205 steps in blocks of 10: the blocks start at steps 5, 15, ..., the last ends at 205
    dp = HorizonDP(fuel, COARSE, np.full(205, 10e3), block_steps=10)
    kind, index, steps = dp.schedule(3, 120, fine=30)
    np.testing.assert_array_equal(index[kind == 0], np.arange(3, 35))  # to a block's start
    np.testing.assert_array_equal(index[kind == 1], np.arange(3, 11))  # steps 35..114
    assert steps == 112  # the last whole block within the 120 steps ends at step 115
    kind, index, steps = dp.schedule(100, 105, fine=30)  # up to the mission's end
    assert steps == 105 and kind[-1] == 1 and index[-1] == 19
    kind, _, steps = dp.schedule(0, 35, fine=30)  # no whole block fits: every stage a step
    assert steps == 35 and not kind.any()
    # a block's demand is the mean over its steps
    p = np.arange(205.0)
    dp = HorizonDP(fuel, COARSE, p, block_steps=10)
    assert dp.mission is not None
    np.testing.assert_allclose(dp.mission[1].p_req_w, p[5:].reshape(20, 10).mean(axis=1))


def test_settings_in_a_policy_name_are_checked_before_any_run_and_name_the_results(folder):
    from agents.evaluate import check_inputs, make_policy
    from agents.inputs import InputError
    from agents.policies.mpc import parse_mpc_name

    assert parse_mpc_name("mpc:noise=0.2:horizon_s=60") == ("mpc", {"noise": 0.2,
                                                                     "horizon_s": 60.0})  # fmt: skip
    path = str(folder / "short.csv")
    for bad, match in (("mpc:noise=-1", "noise must be a finite number >= 0"),
                       ("mpc:horizon_s=2.5", "not a whole number"),
                       ("mpc:colour=1", "'colour=1' is not key=value"),
                       ("mpc:noise=much", "noise = 'much' is not a number"),
                       ("mpc_dp:seed=0.5", "seed must be a whole number")):  # fmt: skip
        with pytest.raises(InputError, match=match) as err:
            check_inputs(["dp", bad], [path], ["fuel"])
        assert err.value.argument == "policies"
    pol = make_policy("mpc:noise=0.2:seed=3", Powertrain(objective="fuel"), path)
    assert pol.name == "mpc (noise=0.2, seed=3)" and pol.noise == 0.2 and pol.seed == 3


def test_a_horizon_without_a_feasible_plan_is_halved_until_it_has_one(fuel):
    from agents.policies.horizon import HorizonDP
    from dp_benchmark.kernels import BIG

    dp = HorizonDP(fuel, COARSE)
    n_s = dp.axes.soc.size

    def terminal(m, c, d):
        j = np.zeros((n_s + 2, d - c), np.float32)
        j[n_s:] = BIG
        return j

    preview = np.full(20, 10e3)
    preview[12] = 2e6  # more than genset and pack together can deliver
    plan = dp.solve(0.6, 40.0, 20, terminal, p_req_w=preview)
    assert plan.halved and plan.steps == 10 and np.isfinite(plan.value)
    whole = dp.solve(0.6, 40.0, 12, terminal, p_req_w=preview)
    assert not whole.halved and whole.steps == 12
