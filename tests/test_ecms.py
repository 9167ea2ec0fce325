"""ECMS and A-ECMS behave as the theory says; the SOC correction they are judged by."""

from __future__ import annotations

import numpy as np
import pytest

from agents.policies.ecms import ECMS, AdaptiveECMS, load_aecms_params, tune_ecms
from agents.policies.interface import PolicyInput
from agents.policies.rollout import make_env, simulate


def _short_cycle(folder, seconds=150):
    import pandas as pd

    t = np.arange(seconds + 1.0)
    ramp = np.minimum(np.minimum(t / 15.0, 1.0), (seconds - t) / 15.0)
    v = 12.0 * np.clip(ramp, 0.0, 1.0)
    grade = 0.05 * np.sin(2 * np.pi * t / 75.0)
    file = folder / "short.csv"
    pd.DataFrame({"time_s": t, "speed_mps": v, "grade": grade}).to_csv(file, index=False)
    return str(file)


@pytest.fixture(scope="module")
def cycle(tmp_path_factory):
    return _short_cycle(tmp_path_factory.mktemp("cycle"))


@pytest.fixture(scope="module")
def pt():
    from exms_gym.powertrain import Powertrain

    return Powertrain(objective="fuel")


def test_a_larger_equivalence_factor_ends_with_a_higher_soc(pt, cycle):
    env = make_env(pt, cycle)
    finals = [simulate(ECMS(pt, s), env).soc_final for s in (0.7, 0.95, 1.2, 1.6)]
    assert np.all(np.diff(finals) >= -1e-12), finals
    assert finals[-1] > finals[0]


def test_bisection_ends_charge_sustaining(pt, cycle):
    t = tune_ecms(pt, cycle)
    assert t.within_tolerance
    assert abs(t.trajectory.soc_final - pt.soc_initial) <= pt.soc_final_tolerance
    # the history brackets the target: some runs ended below SOC0, some above
    finals = [f for _, f in t.history]
    assert min(finals) <= pt.soc_initial <= max(finals)


@pytest.mark.parametrize("objective", ["fuel", "exergy_destruction", "heat_exergy"])
def test_aecms_parameters_exist_for_every_objective(objective):
    p = load_aecms_params(objective)
    assert p["s0"] > 0.0 and p["kp"] >= 0.0 and p["ki_per_s"] >= 0.0


def test_aecms_raises_the_factor_when_soc_is_below_target(pt):
    a = AdaptiveECMS(pt, s0=1.0, kp=2.0, ki_per_s=0.01)
    a.reset()
    s_low = a.factor(PolicyInput(0, 0.0, 0.55, pt.t0_c, 20e3))
    s_low2 = a.factor(PolicyInput(1, 1.0, 0.55, pt.t0_c, 20e3))
    assert s_low == pytest.approx(1.0 + 2.0 * 0.05)
    assert s_low2 > s_low  # the integral grows while the error persists
    a.reset()
    assert a.factor(PolicyInput(0, 0.0, 0.65, pt.t0_c, 20e3)) < 1.0


def test_soc_correction_is_exact_at_soc0_and_has_the_stated_sign(pt):
    from exms_gym.soc_correction import SocCorrection

    corr = SocCorrection.from_powertrain(pt)
    s0 = pt.soc_initial
    assert float(corr.cost(s0, s0)) == 0.0
    assert float(corr.corrected(2.0, s0, s0)) == 2.0
    assert float(corr.cost(s0 - 0.01, s0)) > 0.0  # ended lower: a penalty
    assert float(corr.cost(s0 + 0.01, s0)) < 0.0  # ended higher: a credit


def test_return_equals_minus_the_soc_corrected_cost(pt, cycle):
    from exms_gym.soc_correction import SocCorrection

    env = make_env(pt, cycle)
    tr = simulate(ECMS(pt, 0.8), env)
    corr = SocCorrection.from_powertrain(pt)
    j = float(corr.corrected(tr.objective_value, tr.soc_final, tr.soc[0]))
    assert tr.soc_final != pytest.approx(tr.soc[0], abs=1e-4)  # the correction matters here
    assert -tr.extra["return"] * env.unwrapped.core.reward_scale == pytest.approx(j, rel=1e-9)
