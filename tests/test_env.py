"""ExergyHEV-v0: checkers, determinism, the physics replay, the command limits, the reward."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest

import exms_gym
from exms_gym.env import ExergyHEVEnv
from exms_gym.objectives import OBJECTIVES
from exms_gym.powertrain import Powertrain


@pytest.fixture(scope="module")
def pts():
    first = Powertrain(objective="fuel")
    out = {"fuel": first}
    for obj in OBJECTIVES[1:]:
        out[obj] = Powertrain(first.cfg, objective=obj, maps=first.maps)
    return out


@pytest.fixture(scope="module")
def short_csv(tmp_path_factory):
    """A 40 s hill climb and descent, to reach the end of a mission quickly."""
    t = np.arange(41.0)
    v = np.minimum(t, 12.0) * 1.0
    grade = np.where(t < 20, 0.06, -0.06)
    path = tmp_path_factory.mktemp("cycles") / "hill.csv"
    rows = "\n".join(f"{a:g},{b:g},{c:g}" for a, b, c in zip(t, v, grade, strict=True))
    path.write_text("time_s,speed_mps,grade\n" + rows + "\n")
    return path


def make(pts, objective="fuel", **kw):
    return ExergyHEVEnv(objective=objective, powertrain=pts[objective], **kw)


@pytest.mark.parametrize("objective", OBJECTIVES)
def test_env_checkers_pass_without_warnings(pts, objective):
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check(make(pts, objective), skip_render_check=True)
        sb3_check(make(pts, objective), warn=True)


def rollout(env, seed, n=60, actions=None):
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(123)
    traj = [obs]
    rewards = []
    for k in range(n):
        a = rng.uniform(-1, 1, 1).astype(np.float32) if actions is None else actions[k]
        obs, r, term, trunc, info = env.step(a)
        traj.append(obs)
        rewards.append(r)
        if term:
            break
    return np.array(traj), np.array(rewards), info


def test_same_seed_same_rollout_and_seed_matters(pts, short_csv):
    kw = dict(missions=["munson-slope", str(short_csv)], soc_initial=(0.45, 0.75))
    a = rollout(make(pts, **kw), seed=7)
    b = rollout(make(pts, **kw), seed=7)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    starts = {float(make(pts, **kw).reset(seed=s)[0][0]) for s in range(5)}
    assert len(starts) == 5  # the initial SOC is drawn from the seed


def test_replay_of_a_p_batt_sequence_is_the_powertrain(pts):
    """env.step_p_batt applies P_batt exactly where feasible: the same trajectory and cost
    as Powertrain.step called in a loop."""
    pt = pts["heat_exergy"]
    env = make(pts, "heat_exergy")
    env.reset(seed=0)
    p_req = env.core.p_req_all[:200]
    p_gen = 0.6 * np.maximum(p_req, 0.0) + 5e3 * (1.0 + np.sin(np.arange(200) / 15.0))
    p_batt = p_req - p_gen
    soc, t = 0.6, pt.t0_c
    cost = 0.0
    for k in range(200):
        _, _, _, _, info = env.step_p_batt(p_batt[k])
        ref = pt.step(soc, t, p_batt[k], p_req[k])
        assert bool(ref.feasible) and info["constraint"] == "ok"
        soc, t = float(ref.soc_next), float(ref.t_gen_next_c)
        cost += float(ref.cost)
        assert info["soc"] == pytest.approx(soc, rel=1e-12)
        assert info["t_gen_c"] == pytest.approx(t, rel=1e-12)
        assert info["p_batt_w"] == p_batt[k]
    assert info["cum_cost"] == pytest.approx(cost, rel=1e-12)


def test_action_and_p_batt_paths_agree(pts):
    env_a, env_b = make(pts), make(pts)
    env_a.reset(seed=0)
    env_b.reset(seed=0)
    for a in np.linspace(-0.9, 0.2, 30):
        _, r_a, _, _, info_a = env_a.step(np.array([a], np.float32))
        _, r_b, _, _, info_b = env_b.step_p_batt(info_a["p_batt_cmd_w"])
        assert info_b["soc"] == info_a["soc"] and r_a == r_b


def test_clipped_commands_are_feasible_and_reported(pts, short_csv):
    env = make(pts, "exergy_destruction", missions=str(short_csv), soc_initial=0.41)
    pt = pts["exergy_destruction"]
    for seed in range(3):
        env.reset(seed=seed)
        soc, t = 0.41, pt.t0_c
        for a in (1.0, -1.0) * 20:
            _, _, term, _, info = env.step(np.array([a], np.float32))
            ref = pt.step(soc, t, info["p_batt_w"], info["p_req_w"])
            assert info["sustainable"] == 1.0
            assert bool(ref.feasible), info
            clipped = info["p_batt_clip_w"] != 0.0
            assert clipped == (info["constraint"] != "ok")
            assert info["p_batt_lo_w"] <= info["p_batt_w"] <= info["p_batt_hi_w"]
            soc, t = info["soc"], info["t_gen_c"]
            if term:
                break
    # full genset power from SOC 0.41 charges the battery: the binding limit, worked out
    # by the battery component itself, is the one the environment names
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([1.0], np.float32))
    assert info["constraint"] == _battery_limit(pt, 0.41, info["p_batt_cmd_w"])


def _battery_limit(pt, soc, p_batt_w):
    """The first battery constraint that ``p_batt_w`` breaks at ``soc`` (or ``ok``), from
    :class:`BatteryPack`'s own current and limits."""
    i, solvable = pt.battery.current_a(soc, p_batt_w)
    i_min, i_max = pt.battery.current_limits_a()
    if not solvable:
        return "battery_power"
    if not i_min <= i <= i_max:
        return "cell_current"
    soc_next = soc + float(pt.battery.soc_rate_per_s(i))
    return "soc_low" if soc_next < pt.soc_min else "soc_high" if soc_next > pt.soc_max else "ok"


def test_generator_temperature_limit_binds(pts):
    """0.1 mK below T_gen,max, full genset power would heat the generator past its limit
    well before the charge current binds: the environment holds P_gen where the losses
    keep T_gen' at T_gen,max (Eq. 17 solved on the loss table) and says so. (The margin is
    small because the generator holds 760 kJ/K: 0.01 K of it would take 7.6 kJ of losses
    in the step, more than the genset makes below the charge-current limit.)"""
    pt = pts["fuel"]
    env = make(pts, t_gen_initial_c=pt.t_gen_max_c - 1e-4)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([1.0], np.float32))
    assert info["constraint"] == "t_gen_high"
    assert info["t_gen_c"] == pytest.approx(pt.t_gen_max_c, abs=1e-6)
    assert _battery_limit(pt, 0.6, info["p_batt_w"]) == "ok"
    assert info["p_gen_w"] < info["p_gen_cmd_w"] - 1e3


def test_return_is_minus_the_soc_corrected_cost(pts, short_csv):
    env = make(pts, missions=str(short_csv))
    _, rewards, info = rollout(env, seed=0, n=1000)
    corrected = info["cum_cost"] + env.core.soc_correction.cost(info["soc"], 0.6)
    assert info["soc_correction"] != 0.0
    assert rewards.sum() == pytest.approx(-corrected / env.core.reward_scale, rel=1e-9)


def test_soc_term_and_weights(pts):
    env = make(pts, reward_weights={"soc": 2.0})
    env.reset(seed=0)
    _, r, _, _, info = env.step(np.array([1.0], np.float32))
    assert info["reward_soc"] < 0.0
    assert r == pytest.approx(info["reward_cost"] + info["reward_soc"])


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, 1.01, -2.0])
def test_bad_actions_raise(pts, bad):
    env = make(pts)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(np.array([bad], np.float32))


def test_episode_ends_by_termination(pts, short_csv):
    env = make(pts, missions=str(short_csv))
    traj, rewards, info = rollout(env, seed=0, n=1000)
    assert rewards.size == 40 and info["step"] == 40
    assert np.all([env.observation_space.contains(o) for o in traj])
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.array([0.0], np.float32))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"objective": "speed"}, "unknown objective"),
        ({"missions": "no-such-mission"}, "unknown mission"),
        ({"missions": []}, "missions must be"),
        ({"soc_initial": 0.9}, "soc_initial"),
        ({"reward_weights": {"fuel": 1.0}}, "unknown reward weight"),
        ({"preview_horizons_s": (0,)}, "preview_horizons_s"),
        ({"costs": "spline"}, "unknown costs"),
        ({"render_mode": "ascii"}, "render_mode"),
    ],
)
def test_bad_arguments_refused_at_make(kwargs, match):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # gymnasium's own render-mode warning
        with pytest.raises(ValueError, match=match):
            gym.make(exms_gym.ENV_ID, **kwargs)


def test_bad_cycle_file_refused_at_make(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("time_s,speed_mps\n0,1\n1,-3\n")
    with pytest.raises(ValueError, match="speed"):
        gym.make(exms_gym.ENV_ID, missions=str(path))


def test_registration_idempotent_and_limit_from_mission():
    from exms_gym.missions import load_mission

    exms_gym._register()
    spec = gym.spec(exms_gym.ENV_ID)
    assert spec.max_episode_steps == load_mission("munson-slope").n_steps
    assert spec.entry_point == "exms_gym.env:ExergyHEVEnv"


def test_rgb_array_dashboard(pts):
    env = make(pts, render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.array([0.0], np.float32))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 0  # something is drawn
    env.close()


@pytest.mark.parametrize("objective", OBJECTIVES)
def test_replaying_the_dp_optimum_reproduces_it(pts, short_csv, objective):
    """The DP's optimal P_batt sequence, replayed through the environment, gives the DP's
    trajectory and stage costs to round-off: the forward pass and the environment step
    the same kernels at the same continuous states."""
    from dp_benchmark.grid import DPGrid
    from dp_benchmark.problem import PowertrainStageModel
    from dp_benchmark.solver import solve
    from exms_gym.actions import replay_p_batt
    from exms_gym.env_missions import load_demand

    env = make(pts, objective, missions=str(short_csv))
    p_req = load_demand(str(short_csv), pts[objective].cfg, None)[1]
    model = PowertrainStageModel(pts[objective], p_req)
    sol = solve(model, DPGrid(d_soc=0.001, d_temp_c=2.0, d_p_batt_w=1000.0))
    rep = replay_p_batt(env, sol.p_batt_w, seed=0)
    assert rep.terminated
    assert [i["constraint"] for i in rep.infos] == ["ok"] * sol.p_batt_w.size
    np.testing.assert_allclose([i["soc"] for i in rep.infos], sol.soc[1:], rtol=1e-12)
    np.testing.assert_allclose([i["t_gen_c"] for i in rep.infos], sol.t_gen_c[1:], rtol=1e-12)
    np.testing.assert_allclose([i["cost_step"] for i in rep.infos], sol.stage_cost, rtol=1e-12)


def test_a_mission_beyond_the_observation_bounds_is_refused_naming_where():
    """The observation is scaled by declared bounds; a mission past one is refused, not
    clipped into the observation."""
    from exms_gym.env_missions import check_bounds

    with pytest.raises(ValueError, match=r"the demand P_req, 6\d\d\.\d kW at step \d+ .*500 kW"):
        gym.make(exms_gym.ENV_ID, missions="munson-slope", aux_power_kw=600.0)
    gym.make(exms_gym.ENV_ID, missions="munson-slope", aux_power_kw=40.0)  # within: made
    # a grade past 30 % is beyond what the motors climb, so no drivable cycle reaches it
    p, v, g = np.zeros(4), np.full(4, 0.3), np.array([0.0, 0.1, 0.32, 0.0])
    with pytest.raises(ValueError, match=r"'hill': the grade, 32\.0 % at step 2 \(t = 2 s\).*30 %"):
        check_bounds("hill", p, v, g)
    check_bounds("hill", p, v, np.minimum(g, 0.3))
