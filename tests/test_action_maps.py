"""The action maps of the learned policies (agents.policies.action_maps): the SOC feedback
holds the command charge-sustaining, the kinetic reference lowers the target by what a stop
regenerates, the equivalence map is ECMS at the factor it sets, and every map round-trips
through meta.json."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import exms_gym  # noqa: F401
from agents.policies import action_maps as am
from agents.policies.ecms import ECMS
from agents.policies.interface import PolicyError, PolicyInput
from exms_gym.powertrain import Powertrain


@pytest.fixture(scope="module")
def pt():
    return Powertrain(objective="heat_exergy")


def _inp(soc, speed_mps, remaining, p_req_w=40e3, t_gen_c=40.0):
    """A step whose observation holds the entries the feedback reads."""
    o = np.zeros(9, np.float32)
    o[0], o[am.OBS_SPEED], o[am.OBS_REMAINING] = soc, speed_mps / am.SPEED_SCALE_MPS, remaining
    return PolicyInput(10, 10.0, soc, t_gen_c, p_req_w, 1.0, o)


def _p_gen(pt, amap, inp, r):
    return float(pt.action_map.p_gen(amap.action(pt, inp, 0.6, [r]))[0])


def test_the_band_narrows_from_start_to_end_with_its_exponent(pt):
    for p in (1.0, 0.5, 2.0):
        fb = am.SocFeedback((0.1, 0.01), exponent=p)
        for tau in (1.0, 0.5, 0.25, 0.0):
            b = 0.01 + 0.09 * tau**p
            assert fb.centre(pt, _inp(0.6 - b, 0.0, tau), 0.6) == pytest.approx(1.0, rel=1e-9)
            assert fb.centre(pt, _inp(0.6 + b / 2, 0.0, tau), 0.6) == pytest.approx(-0.5, rel=1e-9)


@pytest.mark.parametrize("kind", am.KINDS)
def test_beyond_the_band_no_action_moves_the_genset_off_charge_sustaining(pt, kind):
    """SOC further than b(τ) below (above) the reference: every r in [-1, 1] commands at
    least (at most) the demand, so the battery is not discharged (charged) further; inside
    the band the equivalence map discharges at a low factor and charges at a high one."""
    fb = am.SocFeedback((0.15, 0.01), exponent=0.5, kinetic_share=0.4)
    amap = am.ResidualMap(80e3, fb) if kind == "residual" else am.EquivalenceMap(0.95, 1.2, fb)
    p_req = 40e3
    for tau in (1.0, 0.3, 0.01):
        b = 0.01 + 0.14 * tau**0.5
        for speed in (0.0, 15.0):
            ref = fb.soc_reference(pt, 0.6, speed)
            for r in np.linspace(-1.0, 1.0, 9):
                low = _p_gen(pt, amap, _inp(ref - 1.01 * b, speed, tau, p_req), r)
                high = _p_gen(pt, amap, _inp(ref + 1.01 * b, speed, tau, p_req), r)
                assert low >= p_req - 1.0 and high <= p_req + 1.0, (tau, speed, r)
    if kind == "equivalence":
        inside = _inp(0.6, 0.0, 1.0, p_req)
        assert _p_gen(pt, amap, inside, -1.0) < p_req < _p_gen(pt, amap, inside, 1.0)


def test_the_kinetic_reference_lies_below_soc0_by_the_share_of_the_stops_charge(pt):
    fb = am.SocFeedback((0.1, 0.01), kinetic_share=0.4)
    assert fb.soc_reference(pt, 0.6, 0.0) == 0.6
    v = 20.0
    e_kin = 0.5 * pt.cfg.vehicle.mass_kg * v**2
    want = 0.6 - 0.4 * e_kin / (pt.battery.capacity_c * float(pt.battery.ocv_pack_v(0.6)))
    assert fb.soc_reference(pt, 0.6, v) == pytest.approx(want, rel=1e-12)
    assert 0.02 < 0.6 - want < 0.04  # 13.4 t at 20 m/s: 2.7 MJ of an 11.5 kWh pack
    assert am.SocFeedback((0.1, 0.01)).soc_reference(pt, 0.6, v) == 0.6
    c0 = fb.centre(pt, _inp(0.59, 0.0, 0.5), 0.6)
    cv = fb.centre(pt, _inp(0.59, v, 0.5), 0.6)
    assert cv == pytest.approx(c0 - (0.6 - want) / (0.01 + 0.09 * 0.5), rel=1e-4)


def test_the_equivalence_map_is_ecms_at_the_factor_it_sets(pt):
    fb = am.SocFeedback((0.1, 0.01))
    amap = am.EquivalenceMap(0.95, 1.3, fb)
    ecms = ECMS(pt, s=1.0)
    for soc, r in ((0.6, 0.0), (0.58, 0.5), (0.63, -1.0), (0.55, 1.0)):
        inp = _inp(soc, 10.0, 0.5, p_req_w=25e3)
        s = amap.factor(pt, inp, 0.6, [r])
        assert s == pytest.approx(0.95 * 1.3 ** (r + (0.6 - soc) / 0.055), rel=1e-9)
        c = (0.6 - soc) / 0.055
        lo, hi = (inp.p_req_w if c >= 1 else -np.inf), (inp.p_req_w if c <= -1 else np.inf)
        want = ecms.choose(inp, s, lo, hi)
        assert _p_gen(pt, amap, inp, r) == pytest.approx(want, abs=1.0)
    # a higher factor prices charge higher: the genset never runs lower for it
    inp = _inp(0.6, 10.0, 0.5, p_req_w=25e3)
    p = [_p_gen(pt, amap, inp, r) for r in np.linspace(-1.0, 1.0, 9)]
    assert all(b >= a - 1.0 for a, b in zip(p, p[1:], strict=False)) and p[-1] > p[0]


def test_maps_round_trip_through_meta():
    hp = {"action_map": {"kind": "residual", "span_kw": 80, "soc_feedback_band": [0.15, 0.01],
                         "soc_feedback_exponent": 0.5, "soc_reference_kinetic_share": 0.4}}  # fmt: skip
    m = am.from_hyperparams(hp, "fuel")
    assert m == am.ResidualMap(80e3, am.SocFeedback((0.15, 0.01), 0.5, 0.4))
    assert am.from_meta({"action_map": m.record()}) == m
    assert am.from_hyperparams({}, "fuel") is None and am.from_meta({}) is None
    # the equivalence map takes the objective's tuned ECMS factor when none is given
    from agents.policies.ecms import load_aecms_params

    e = am.from_hyperparams({"action_map": {"kind": "equivalence", "gain": 1.3}}, "heat_exergy")
    assert e == am.EquivalenceMap(load_aecms_params("heat_exergy")["s0"], 1.3)
    assert am.from_meta({"action_map": e.record()}) == e


@pytest.mark.parametrize(
    "spec, match",
    [
        ({"kind": "residual", "span_kw": 0.0}, "span"),
        ({"kind": "residual", "span_kw": math.nan}, "span"),
        ({"kind": "residual"}, "span_kw"),
        ({"kind": "residual", "span_kw": 60, "soc_feedback_band": [0.01, 0.1]}, "start >= end"),
        ({"kind": "residual", "span_kw": 60, "soc_feedback_band": [0.1]}, "pair"),
        (
            {
                "kind": "residual",
                "span_kw": 60,
                "soc_feedback_band": [0.1, 0.01],
                "soc_feedback_exponent": 0.0,
            },
            "exponent",
        ),  # fmt: skip
        (
            {
                "kind": "residual",
                "span_kw": 60,
                "soc_feedback_band": [0.1, 0.01],
                "soc_reference_kinetic_share": 1.5,
            },
            "kinetic",
        ),  # fmt: skip
        ({"kind": "residual", "span_kw": 60, "gain": 1.3}, "unknown keys gain"),
        ({"kind": "equivalence", "s0": 1.0, "gain": 1.0}, "gain"),
        ({"kind": "equivalence", "s0": -1.0, "gain": 1.3}, "s0"),
        ({"kind": "equivalence", "s0": 1.0}, "needs gain"),
        ({"kind": "bang-bang"}, "kind"),
    ],
)
def test_bad_settings_are_refused_by_name(spec, match):
    with pytest.raises(PolicyError, match=match):
        am.from_hyperparams({"action_map": spec}, "fuel")


@pytest.mark.parametrize("kind", am.KINDS)
def test_the_wrapper_applies_the_map_at_the_state_the_step_starts_from(pt, kind):
    fb = am.SocFeedback((0.1, 0.01), kinetic_share=0.4)
    amap = am.ResidualMap(60e3, fb) if kind == "residual" else am.EquivalenceMap(0.95, 1.3, fb)
    env = am.MappedAction(gym.make("ExergyHEV-v0", objective="heat_exergy", powertrain=pt), amap)
    obs, info = env.reset(seed=1)
    soc0, soc, tg = float(info["soc_initial"]), float(info["soc"]), float(info["t_gen_c"])
    checked = 0
    for k, r in enumerate((0.3, -0.7, 1.0, -0.2, 0.0)):
        inp = PolicyInput(k, float(k), soc, tg, env.unwrapped.p_req_w, 1.0, obs)
        p_want = float(pt.action_map.p_gen(amap.action(pt, inp, soc0, [r]))[0])
        obs, _, _, _, step = env.step(np.array([r], np.float32))
        if step["constraint"] == "ok":  # the command applied as given
            assert step["p_gen_w"] == pytest.approx(p_want, abs=1.0), (kind, r)
            checked += 1
        soc, tg = float(step["soc"]), float(step["t_gen_c"])
    assert checked >= 3


def test_rl_prior_is_the_shipped_ppo_map_with_the_action_held_at_zero():
    """``exms evaluate``'s rl_prior: the map of the shipped PPO model, r = 0 at every step,
    so that its run is the learned policy's starting point."""
    from agents.evaluate import make_policy
    from agents.policies.rl import RLPolicy, shipped_policy_dir
    from agents.policies.rollout import make_env, simulate

    pt = Powertrain(objective="fuel")
    pol = make_policy("rl_prior", pt, "munson-slope")
    assert isinstance(pol, am.MapPolicy) and pol.name == "rl_prior"
    shipped = RLPolicy(shipped_policy_dir("ppo", "fuel")).amap
    assert pol.amap == shipped and pol.describe()["action_map"] == shipped.record()
    tr = simulate(pol, make_env(pt, "munson-slope"))
    # the same run, step by step, from the map at r = 0
    env = make_env(pt, "munson-slope")
    obs, info = env.reset()
    soc, tg, soc0 = info["soc"], info["t_gen_c"], info["soc"]
    for k in range(60):
        inp = PolicyInput(k, float(k), soc, tg, env.unwrapped.p_req_w, 1.0, obs)
        a = shipped.action(pt, inp, soc0, [0.0])
        assert float(a[0]) == pytest.approx(float(tr.action[k]), abs=1e-7), k
        obs, _, _, _, step = env.step(a)
        soc, tg = step["soc"], step["t_gen_c"]
