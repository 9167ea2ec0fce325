"""The policy interface, the rule-based policies and the rollout in ExergyHEV-v0."""

from __future__ import annotations

import numpy as np
import pytest

from agents.policies.candidates import candidates, command_action
from agents.policies.ecms import ECMS, AdaptiveECMS
from agents.policies.interface import Policy, PolicyError, PolicyInput
from agents.policies.rollout import make_env, simulate
from agents.policies.rule_based import PowerFollower, Thermostat

MUNSON = ("munson", "munson-slope", "munson-slope-aux40")


@pytest.fixture(scope="module")
def pt():
    from exms_gym.powertrain import Powertrain

    return Powertrain(objective="fuel")


def _policies(pt):
    return [Thermostat(pt), PowerFollower(pt), ECMS(pt, 1.0), AdaptiveECMS(pt)]


@pytest.mark.parametrize("mission", MUNSON)
def test_every_policy_stays_in_the_action_space_and_the_soc_window(pt, mission):
    env = make_env(pt, mission)
    for pol in _policies(pt):
        tr = simulate(pol, env)
        assert tr.t_s.size == env.unwrapped.core.mission_steps[0]
        assert np.all(np.abs(tr.action) <= 1.0), pol.name
        assert tr.soc.min() >= pt.soc_min - 1e-9, pol.name
        assert tr.soc.max() <= pt.soc_max + 1e-9, pol.name
        assert tr.t_gen_c.max() <= pt.t_gen_max_c + 1e-9, pol.name
        if pol.name != "thermostat":  # blind to T_gen, it may meet an unsustainable peak
            assert tr.extra["unsustainable_steps"] == 0, pol.name
        assert np.all(np.isfinite(tr.cost)) and tr.objective_value > 0.0


def test_model_based_commands_are_feasible_so_the_env_does_not_clip(pt):
    env = make_env(pt, "munson")
    for pol in (PowerFollower(pt), AdaptiveECMS(pt)):
        tr = simulate(pol, env)
        # away from the SOC limits every command is one the powertrain accepts as it is
        assert tr.extra["clipped_steps"] == 0, pol.name


def test_action_map_round_trips_and_refuses_out_of_range(pt):
    p = np.array([pt.p_gen_min_w, 0.5 * pt.p_gen_max_w, pt.p_gen_max_w])
    for x in p:
        a = command_action(pt, x)
        assert a.shape == (1,) and a.dtype == np.float32 and -1.0 <= a[0] <= 1.0
        assert pt.action_map.p_gen(a[0]) == pytest.approx(x, abs=0.05)
    with pytest.raises(PolicyError, match="outside"):
        command_action(pt, pt.p_gen_max_w + 10.0)
    with pytest.raises(PolicyError, match="finite"):
        command_action(pt, float("nan"))


def test_candidates_flag_what_the_powertrain_refuses(pt):
    inp = PolicyInput(0, 0.0, pt.soc_min + 1e-4, pt.t0_c, 150e3)
    c = candidates(pt, inp)
    # at the bottom of the window, a genset below the demand drains the battery: refused
    low = c.p_gen_w < 100e3
    assert not c.feasible[low].any()
    assert c.feasible[~low].any()


def test_thermostat_switches_with_hysteresis(pt):
    th = Thermostat(pt, soc_low=0.55, soc_high=0.65)
    th.reset()

    def p_gen(soc):
        a = th.act(PolicyInput(0, 0.0, soc, pt.t0_c, 20e3))
        return float(pt.action_map.p_gen(a[0]))

    assert p_gen(0.60) == pytest.approx(pt.p_gen_min_w, abs=1.0)  # starts off
    assert p_gen(0.54) > 50e3  # on below soc_low
    assert p_gen(0.60) > 50e3  # stays on inside the band
    assert p_gen(0.66) == pytest.approx(pt.p_gen_min_w, abs=1.0)  # off above soc_high
    th.reset()
    assert not th.on


def test_power_follower_raises_genset_power_when_soc_is_low(pt):
    pf = PowerFollower(pt)
    lo = pf.act(PolicyInput(0, 0.0, 0.55, pt.t0_c, 30e3))
    hi = pf.act(PolicyInput(0, 0.0, 0.60, pt.t0_c, 30e3))
    assert lo[0] > hi[0]
    assert pt.action_map.p_gen(hi[0]) == pytest.approx(30e3, abs=1.0)


def test_bad_settings_are_refused(pt):
    with pytest.raises(PolicyError, match="soc_low < soc_high"):
        Thermostat(pt, soc_low=0.7, soc_high=0.6)
    with pytest.raises(PolicyError, match="gain_w"):
        PowerFollower(pt, gain_w=-1.0)
    with pytest.raises(PolicyError, match="finite"):
        ECMS(pt, s=float("nan"))


def test_simulate_refuses_an_action_outside_the_space(pt):
    class Wild(Policy):
        name = "wild"

        def act(self, inp):
            return np.array([1.5], np.float32)

    with pytest.raises(PolicyError, match="outside"):
        simulate(Wild(), make_env(pt, "munson"))
