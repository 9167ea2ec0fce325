"""The residual action of the learned policies (agents.policies.residual): the SOC feedback
holds the command charge-sustaining, the kinetic reference lowers the target by what a stop
regenerates, and the map round-trips through meta.json."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import exms_gym  # noqa: F401
from agents.policies.interface import PolicyError
from agents.policies.residual import SPEED_SCALE_MPS, ResidualAction, ResidualMap
from exms_gym.powertrain import Powertrain


@pytest.fixture(scope="module")
def pt():
    return Powertrain(objective="fuel")


def _obs(soc, speed_mps, remaining):
    """An observation with the entries the map reads (SOC, speed, time remaining)."""
    o = np.zeros(9, np.float32)
    o[0], o[-3], o[-1] = soc, speed_mps / SPEED_SCALE_MPS, remaining
    return o


def _p_gen(pt, rmap, obs, soc0, p_req, r):
    return float(pt.action_map.p_gen(rmap.action(pt, obs, soc0, p_req, [r]))[0])


def test_the_band_narrows_from_start_to_end_with_its_exponent(pt):
    for p in (1.0, 0.5, 2.0):
        m = ResidualMap(60e3, (0.1, 0.01), band_exponent=p)
        for tau in (1.0, 0.5, 0.25, 0.0):
            b = 0.01 + 0.09 * tau**p
            # at SOC_0 - b the centre is +1 exactly, at SOC_0 + b/2 it is -1/2
            assert m.centre(pt, _obs(0.6 - b, 0.0, tau), 0.6) == pytest.approx(1.0, rel=1e-5)
            assert m.centre(pt, _obs(0.6 + b / 2, 0.0, tau), 0.6) == pytest.approx(-0.5, rel=1e-4)


def test_beyond_the_band_no_residual_moves_the_genset_off_charge_sustaining(pt):
    """SOC further than b(τ) below (above) the reference: every r in [-1, 1] commands at
    least (at most) the demand, so the battery is not discharged (charged) further."""
    m = ResidualMap(80e3, (0.15, 0.01), band_exponent=0.5, kinetic_share=0.4)
    p_req = 40e3
    for tau in (1.0, 0.3, 0.01):
        b = 0.01 + 0.14 * tau**0.5
        for speed in (0.0, 15.0):
            ref = m.soc_reference(pt, 0.6, speed)
            for r in np.linspace(-1.0, 1.0, 9):
                low = _p_gen(pt, m, _obs(ref - 1.01 * b, speed, tau), 0.6, p_req, r)
                high = _p_gen(pt, m, _obs(ref + 1.01 * b, speed, tau), 0.6, p_req, r)
                assert low >= p_req - 1e-6 and high <= p_req + 1e-6, (tau, speed, r)


def test_the_kinetic_reference_lies_below_soc0_by_the_share_of_the_stops_charge(pt):
    m = ResidualMap(60e3, (0.1, 0.01), kinetic_share=0.4)
    assert m.soc_reference(pt, 0.6, 0.0) == 0.6
    v = 20.0
    e_kin = 0.5 * pt.cfg.vehicle.mass_kg * v**2
    want = 0.6 - 0.4 * e_kin / (pt.battery.capacity_c * float(pt.battery.ocv_pack_v(0.6)))
    assert m.soc_reference(pt, 0.6, v) == pytest.approx(want, rel=1e-12)
    assert 0.02 < 0.6 - want < 0.04  # 13.4 t at 20 m/s: 2.7 MJ of an 11.5 kWh pack
    assert ResidualMap(60e3, (0.1, 0.01)).soc_reference(pt, 0.6, v) == 0.6
    # at speed the centre charges less than at a standstill, by the reference's shift
    c0 = m.centre(pt, _obs(0.59, 0.0, 0.5), 0.6)
    cv = m.centre(pt, _obs(0.59, v, 0.5), 0.6)
    assert cv == pytest.approx(c0 - (0.6 - want) / (0.01 + 0.09 * 0.5), rel=1e-4)


def test_the_map_round_trips_through_meta_and_old_metas_read_as_trained():
    hp = {"residual_span_kw": 80, "soc_feedback_band": [0.15, 0.01],
          "soc_feedback_exponent": 0.5, "soc_reference_kinetic_share": 0.4}  # fmt: skip
    m = ResidualMap.from_hyperparams(hp)
    assert m == ResidualMap(80e3, (0.15, 0.01), 0.5, 0.4)
    assert ResidualMap.from_meta(m.record()) == m
    old = {"residual_span_w": 60e3, "soc_feedback_band": [0.1, 0.01]}
    assert ResidualMap.from_meta(old) == ResidualMap(60e3, (0.1, 0.01), 1.0, 0.0)
    assert ResidualMap.from_hyperparams({}) is None and ResidualMap.from_meta({}) is None


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"span_w": 0.0}, "span"),
        ({"span_w": math.nan}, "span"),
        ({"band": (0.01, 0.1)}, "start >= end"),
        ({"band": (0.1,)}, "pair"),
        ({"band": (0.1, 0.0)}, "start >= end"),
        ({"band_exponent": 0.0}, "exponent"),
        ({"band_exponent": math.inf}, "exponent"),
        ({"kinetic_share": 1.5}, "kinetic"),
        ({"kinetic_share": "much"}, "kinetic"),
    ],
)
def test_bad_settings_are_refused_by_name(kwargs, match):
    args = {"span_w": 60e3, "band": (0.1, 0.01), **kwargs}
    with pytest.raises(PolicyError, match=match):
        ResidualMap(**args)


def test_the_wrapper_applies_the_map_to_the_raw_observation(pt):
    """ResidualAction's command is the map's at the observation the step starts from."""
    m = ResidualMap(60e3, (0.1, 0.01), kinetic_share=0.4)
    env = ResidualAction(gym.make("ExergyHEV-v0", objective="fuel", powertrain=pt), m)
    obs, info = env.reset(seed=1)
    u = env.unwrapped
    checked = 0
    for r in (0.3, -0.7, 1.0, -0.2, 0.0):
        want = m.action(pt, obs, float(info["soc_initial"]), u.p_req_w, [r])
        p_want = float(pt.action_map.p_gen(want)[0])
        obs, _, _, _, step_info = env.step(np.array([r], np.float32))
        if step_info["constraint"] == "ok":  # the command applied as given
            assert step_info["p_gen_w"] == pytest.approx(p_want, abs=1.0), r
            checked += 1
    assert checked >= 3
