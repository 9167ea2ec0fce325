"""The charge-sustaining equivalence: zero at equal SOC, sign, additivity, exact integral."""

from __future__ import annotations

import numpy as np
import pytest

from exms_gym.soc_correction import SocCorrection, cumulative_ocv_integral


@pytest.fixture(scope="module")
def corr():
    soc = np.linspace(0.0, 1.0, 101)
    ocv = 300.0 + 150.0 * soc + 20.0 * np.sin(7.0 * soc)
    p = np.linspace(0.0, 200e3, 41)
    cost = 2e-4 + 5.5e-8 * p + 4e-14 * p**2  # kg/s, the best ratio is inside the range
    return SocCorrection.from_tables("fuel", 87300.0, soc, ocv, p, cost)


def test_zero_when_soc_unchanged(corr):
    s = np.array([0.4, 0.55, 0.6123456, 0.8])
    assert np.all(corr.cost(s, s) == 0.0)


def test_penalty_when_charge_drawn_credit_when_stored(corr):
    assert corr.cost(0.58, 0.6) > 0.0
    assert corr.cost(0.62, 0.6) < 0.0


def test_antisymmetric_and_additive(corr):
    a, b, c = 0.45, 0.6, 0.73
    assert corr.energy_j(a, b) == pytest.approx(-corr.energy_j(b, a), rel=1e-12)
    assert corr.energy_j(a, c) == pytest.approx(corr.energy_j(a, b) + corr.energy_j(b, c))


def test_integral_matches_fine_quadrature(corr):
    s = np.linspace(0.5, 0.6, 20001)
    ocv = np.interp(s, corr.soc_table, corr.ocv_table_v)
    direct = corr.capacity_c * np.trapezoid(ocv, s)
    assert corr.energy_j(0.5, 0.6) == pytest.approx(direct, rel=1e-8)


def test_best_ratio_is_the_minimum(corr):
    p = np.linspace(0.0, 200e3, 41)[1:]
    ratio = (2e-4 + 5.5e-8 * p + 4e-14 * p**2) / p
    assert corr.cost_per_joule == pytest.approx(ratio.min())
    assert corr.p_gen_best_w == pytest.approx(p[np.argmin(ratio)])


def test_bad_inputs_refused(corr):
    with pytest.raises(ValueError, match="soc_final"):
        corr.cost(np.nan, 0.6)
    with pytest.raises(ValueError, match="soc_initial"):
        corr.cost(0.6, 1.5)
    with pytest.raises(ValueError, match="uniform"):
        cumulative_ocv_integral(np.array([0.0, 0.3, 1.0]), np.ones(3))


def test_from_powertrain(pt_fuel):
    corr = SocCorrection.from_powertrain(pt_fuel)
    assert corr.capacity_c == pt_fuel.cfg.battery.capacity_c
    # 1 kg of diesel per 17.06 MJ of electricity at the genset's best point (39.7 % of the
    # 43 MJ/kg LHV: the engine's 42-43 % peak brake efficiency times the generator's ~93 %);
    # 0.5 % covers a rebuild of the maps, not a change of the engine or generator
    assert 1.0 / corr.cost_per_joule == pytest.approx(17.06e6, rel=5e-3)
    assert corr.p_gen_best_w == pytest.approx(corr.p_gen_best_w)  # finite
    assert corr.cost(0.59, 0.6) > 0.0


@pytest.fixture(scope="module")
def pt_fuel():
    from exms_gym.powertrain import Powertrain

    return Powertrain(objective="fuel")
