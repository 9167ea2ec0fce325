"""Species thermo from Cantera's NASA-7 data, the reference environment and the fuel."""

from __future__ import annotations

import cantera as ct
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from exms_gym.components import thermo as th
from exms_gym.config import load_vehicle_config

CFG = load_vehicle_config()
ENV = th.ReferenceEnvironment.from_config(CFG.reference)
FUEL = th.Fuel.from_config(CFG.engine, ENV)
GAS = ct.Solution("gri30.yaml")
T_GRID = np.array([250.0, 298.15, 650.0, 999.0, 1001.0, 1800.0, 2900.0, 3500.0])


def _composition(weights: list[float]) -> np.ndarray:
    w = np.asarray(weights, dtype=float)
    return w / w.sum()


compositions = st.lists(st.floats(0.01, 1.0), min_size=5, max_size=5).map(_composition)
temperatures = st.floats(th.T_MIN_K, th.T_MAX_K)


def test_species_match_cantera_on_both_branches():
    h = th.enthalpy_molar(T_GRID)
    s = th.entropy_molar(T_GRID)
    cp = th.cp_molar(T_GRID)
    shift = th.R_GAS * np.log(ct.one_atm / th.STANDARD_PRESSURE_PA)  # 1 atm data -> 1 bar
    for k, name in enumerate(th.SPECIES):
        sp = GAS.species(name).thermo
        for i, t in enumerate(T_GRID):
            assert h[i, k] == pytest.approx(sp.h(t) / 1000.0, rel=1e-9, abs=1e-6)
            assert s[i, k] == pytest.approx(sp.s(t) / 1000.0 + shift, rel=1e-9)
            assert cp[i, k] == pytest.approx(sp.cp(t) / 1000.0, rel=1e-9)


def test_mixture_entropy_matches_a_cantera_gas_state():
    x = np.array([0.70, 0.10, 0.08, 0.10, 0.02])
    GAS.TPX = 1500.0, 5e5, dict(zip(th.SPECIES, x, strict=True))
    assert th.mixture_entropy_molar(1500.0, 5e5, x) == pytest.approx(GAS.entropy_mole / 1e3)
    assert th.mixture_enthalpy_molar(1500.0, x) == pytest.approx(GAS.enthalpy_mole / 1e3)
    assert th.mixture_cp_molar(1500.0, x) == pytest.approx(GAS.cp_mole / 1e3)


def test_gibbs_matches_cantera_at_the_standard_pressure():
    # g° = h - T s° with Cantera's own h and s (1 atm data moved to P° = 1 bar)
    g = th.gibbs_molar(T_GRID)
    shift = th.R_GAS * np.log(ct.one_atm / th.STANDARD_PRESSURE_PA)
    for k, name in enumerate(th.SPECIES):
        sp = GAS.species(name).thermo
        want = np.array([sp.h(t) / 1e3 - t * (sp.s(t) / 1e3 + shift) for t in T_GRID])
        np.testing.assert_allclose(g[:, k], want, rtol=1e-9, atol=1e-6)


def test_branches_join_at_the_mid_temperature():
    data = th.species_coefficients()
    t = np.asarray(data.t_mid_k)
    low, high = th._h_rt(t, data.low), th._h_rt(t, data.high)
    np.testing.assert_allclose(th.R_GAS * t * np.diagonal(low - high), 0.0, atol=0.01)
    ds = th._s_r(t, data.low) - th._s_r(t, data.high)
    np.testing.assert_allclose(th.R_GAS * np.diagonal(ds), 0.0, atol=1e-4)


@settings(max_examples=40, deadline=None)
@given(t=st.floats(300.0, 3400.0).filter(lambda t: abs(t - 1000.0) > 0.01))
def test_cp_is_dh_dt_and_cp_over_t_is_ds_dt(t):
    dt = 1e-3
    dh = (th.enthalpy_molar(t + dt) - th.enthalpy_molar(t - dt)) / (2 * dt)
    ds = (th.entropy_molar(t + dt) - th.entropy_molar(t - dt)) / (2 * dt)
    cp = th.cp_molar(t)
    np.testing.assert_allclose(dh, cp, rtol=1e-5)
    np.testing.assert_allclose(ds, cp / t, rtol=1e-5)


def test_properties_broadcast_with_a_species_axis():
    t = np.full((3, 4), 900.0)
    assert th.enthalpy_molar(t).shape == (3, 4, 5)
    assert th.gibbs_molar(900.0).shape == (5,)
    assert th.species_coefficients() is th.species_coefficients()  # read once


@pytest.mark.parametrize("bad", [np.nan, np.inf, 150.0, 4000.0])
def test_temperature_outside_the_data_is_refused(bad):
    with pytest.raises(ValueError, match="NASA-7"):
        th.enthalpy_molar(np.array([500.0, bad]))


def test_bad_mole_fractions_are_refused():
    with pytest.raises(ValueError, match="sum to one"):
        th.mixture_enthalpy_molar(500.0, [0.5, 0.2, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="non-negative"):
        th.mixture_enthalpy_molar(500.0, [1.2, -0.2, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="species"):
        th.mixture_enthalpy_molar(500.0, [0.5, 0.5])


def test_reference_environment_carries_the_inert_rest_as_argon():
    f0 = ENV.mole_fractions
    assert f0.sum() == pytest.approx(1.0)
    assert f0[th.AR] == pytest.approx(1.0 - 0.7567 - 0.2035 - 0.0312 - 0.0003)
    assert ENV.t0_k == pytest.approx(298.15) and ENV.p0_pa == pytest.approx(1e5)
    full = CFG.reference.model_copy(update={"mole_fraction_n2": 0.765})
    with pytest.raises(ValueError, match="inert rest"):
        th.ReferenceEnvironment.from_config(full)


@settings(max_examples=40, deadline=None)
@given(t=temperatures)
def test_physical_exergy_is_nonnegative_and_zero_at_t0(t):
    psi = ENV.physical_exergy_molar(np.array([t, ENV.t0_k]))
    assert np.all(psi[0] >= -1e-9)
    np.testing.assert_allclose(psi[1], 0.0, atol=1e-8)


def test_physical_exergy_rises_away_from_t0():
    t = np.linspace(ENV.t0_k, 3000.0, 200)
    psi = ENV.physical_exergy_molar(t)
    assert np.all(np.diff(psi, axis=0) > 0.0)


@settings(max_examples=60, deadline=None)
@given(x=compositions, t=temperatures)
def test_stream_exergy_is_nonnegative_and_zero_in_the_dead_state(x, t):
    # sum f R T0 ln(f/f0) is a relative entropy (>= 0) and psi_ph >= 0
    assert ENV.flow_exergy_molar(t, x) >= -1e-9
    assert ENV.flow_exergy_molar(ENV.t0_k, ENV.mole_fractions) == pytest.approx(0.0, abs=1e-8)
    assert np.all(ENV.chemical_exergy_molar(ENV.mole_fractions) == 0.0)


def test_stream_exergy_equals_the_table_1_sum():
    x = np.array([[0.70, 0.10, 0.08, 0.10, 0.02], [0.70, 0.30, 0.0, 0.0, 0.0]])
    t = np.array([900.0, 400.0])
    safe = np.where(x > 0, x, 1.0)
    ch = np.where(x > 0, x * th.R_GAS * ENV.t0_k * np.log(safe / ENV.mole_fractions), 0.0)
    expected = np.sum(x * ENV.physical_exergy_molar(t) + ch, axis=-1)
    np.testing.assert_allclose(ENV.flow_exergy_molar(t, x), expected, rtol=1e-12)


@settings(max_examples=40, deadline=None)
@given(x=compositions, t=st.floats(250.0, 3400.0))
def test_temperature_solve_inverts_enthalpy_and_internal_energy(x, t):
    # to 1e-3 K: at the 1000 K branch joint the data's own step (~5 mJ/mol) allows a few 1e-5 K
    h = th.mixture_enthalpy_molar(t, x)
    assert th.solve_temperature(h, x) == pytest.approx(t, rel=1e-10, abs=1e-3)
    u = h - th.R_GAS * t
    t_u = th.solve_temperature(u, x, 600.0, constant_volume=True)
    assert t_u == pytest.approx(t, rel=1e-10, abs=1e-3)


def test_temperature_solve_refuses_an_unreachable_target():
    x = ENV.mole_fractions
    with pytest.raises(ValueError, match="range"):
        th.solve_temperature(th.mixture_enthalpy_molar(3400.0, x) + 1e6, x)


def test_fuel_exergy_factor_reads_eq_12_with_h_over_c():
    # 1.04224 + 0.011925 * 23/12 - 0.042/12 (the x/y misprint would give 1.0450)
    assert FUEL.exergy_factor == pytest.approx(1.061596, abs=1e-6)
    assert FUEL.molar_mass_kg_per_mol == pytest.approx(12 * 0.012011 + 23 * 0.001008)


def test_fuel_enthalpy_is_consistent_with_the_lhv():
    h = {name: GAS.species(name).thermo.h(ENV.t0_k) / 1e3 for name in ("O2", "CO2", "H2O")}
    h = np.array([0.0, h["O2"], h["CO2"], h["H2O"], 0.0])  # Cantera's, in SPECIES order
    released = (
        FUEL.enthalpy_t0_j_per_mol
        + FUEL.o2_per_fuel * h[th.O2]
        - FUEL.x * h[th.CO2]
        - FUEL.y / 2 * h[th.H2O]
    )
    assert released == pytest.approx(CFG.engine.lhv_j_per_kg * FUEL.molar_mass_kg_per_mol)


def test_fuel_gibbs_reproduces_its_chemical_exergy_in_the_environment():
    mu = ENV.chemical_potentials
    work = (
        FUEL.gibbs_molar(ENV.t0_k)
        + FUEL.o2_per_fuel * mu[th.O2]
        - FUEL.x * mu[th.CO2]
        - FUEL.y / 2 * mu[th.H2O]
    )
    assert work == pytest.approx(FUEL.exergy_factor * FUEL.lhv_j_per_mol, rel=1e-12)
    # between the liquid (490) and vapour (625) standard entropies of n-dodecane
    assert 480.0 < FUEL.entropy_t0_j_per_mol_k < 630.0


def test_fuel_gibbs_slope_is_minus_its_entropy():
    t, dt = np.array([600.0, 1500.0]), 1e-3
    slope = (FUEL.gibbs_molar(t + dt) - FUEL.gibbs_molar(t - dt)) / (2 * dt)
    np.testing.assert_allclose(slope, -FUEL.entropy_molar(t), rtol=1e-6)
    assert np.all(np.diff(FUEL.enthalpy_molar(np.array([300.0, 800.0, 1600.0]))) > 0)
