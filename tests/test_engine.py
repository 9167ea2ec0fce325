"""Diesel engine mean-value model: balances, calibration targets, signs, the paper's trends."""

from __future__ import annotations

from dataclasses import fields

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from exms_gym.components import thermo as th
from exms_gym.components.engine import RPM_TO_RAD_S, DieselEngine, EnginePoint
from exms_gym.config import load_vehicle_config

CFG = load_vehicle_config()
ENGINE = DieselEngine(CFG.engine, CFG.reference)
RPM = np.linspace(800.0, 2100.0, 131)
W = RPM * RPM_TO_RAD_S
CSV_COLUMNS = [
    "speed_rpm", "torque_nm", "p_eng_w", "fuel_g_s", "p_fuel_w", "p_fric_w", "q_cyl_w",
    "h_exh_w", "t_exh_k", "x_fuel_w", "x_intake_w", "x_work_w", "x_heat_w", "x_exh_w",
    "x_comb_w", "x_fric_w", "x_others_w", "t_cyl_k", "p_cyl_bar", "lambda", "feasible",
]  # fmt: skip
POWERS_W = np.arange(20e3, 255e3, 10e3)


@pytest.fixture(scope="module")
def engine_map() -> EnginePoint:
    """The 131 speeds x 200 torques map (zero torque and the lowest speed included)."""
    return ENGINE.evaluate(W[:, None], np.linspace(0.0, 1600.0, 200)[None, :])


@pytest.fixture(scope="module")
def power_lines() -> dict[float, EnginePoint]:
    """Constant-power curves P = omega tau over the speed range."""
    return {p: ENGINE.evaluate(W, p / W) for p in POWERS_W}


def _rated() -> EnginePoint:
    w = CFG.engine.speed_max_rpm * RPM_TO_RAD_S
    return ENGINE.evaluate(w, ENGINE.full_load_torque_nm(w))


def test_first_law_closes_to_round_off(engine_map):
    p = engine_map
    scale = np.max(p.p_fuel_w)
    assert np.max(np.abs(p.energy_residual_w())) <= 1e-12 * scale
    # the exhaust enthalpy rise over the intake is what the exhaust temperature carries
    w = p.speed_rpm * RPM_TO_RAD_S
    _, t_im, n_air = ENGINE.air_path(w, p.p_fuel_w)
    n_f = p.fuel_g_s * 1e-3 / ENGINE.fuel.molar_mass_kg_per_mol
    nu_i, f_e, nu_e = ENGINE._exhaust_moles(p.lambda_)
    np.testing.assert_allclose(n_f * nu_i.sum(axis=-1), n_air, rtol=1e-12)
    f_i, t0 = ENGINE.env.mole_fractions, ENGINE.t0_k
    h_e = (
        n_f
        * nu_e.sum(axis=-1)
        * (th.mixture_enthalpy_molar(p.t_exh_k, f_e) - th.mixture_enthalpy_molar(t0, f_e))
    )
    h_i = n_air * (th.mixture_enthalpy_molar(t_im, f_i) - th.mixture_enthalpy_molar(t0, f_i))
    np.testing.assert_allclose(h_e - h_i, p.h_exh_w, rtol=1e-9, atol=1e-6 * scale)
    # and the intake carries exactly its Table 1 exergy (reference composition: thermal only)
    f_b = np.broadcast_to(f_i, w.shape + (5,))
    np.testing.assert_allclose(p.x_intake_w, n_air * ENGINE.env.flow_exergy_molar(t_im, f_b))


def test_exergy_balance_closes_to_round_off(engine_map):
    scale = np.max(engine_map.x_fuel_w)
    assert np.max(np.abs(engine_map.exergy_residual_w())) <= 1e-10 * scale


def test_exergy_terms_take_the_table_1_forms(engine_map):
    p, env, fuel = engine_map, ENGINE.env, ENGINE.fuel
    t0 = ENGINE.t0_k
    np.testing.assert_allclose(p.x_work_w, -p.p_eng_w)
    np.testing.assert_allclose(p.x_heat_w, (1.0 - t0 / p.t_cyl_k) * -p.q_cyl_w)
    n_f = p.fuel_g_s * 1e-3 / fuel.molar_mass_kg_per_mol
    nu_i, f_e, nu_e = ENGINE._exhaust_moles(p.lambda_)
    n_e = nu_e.sum(axis=-1)
    np.testing.assert_allclose(
        p.x_exh_w, -n_f * n_e * env.flow_exergy_molar(p.t_exh_k, f_e), rtol=1e-12
    )
    # X_comb: -(T0/T_cyl) x (Gibbs energy of fuel + trapped air - products at T_cyl, P_cyl),
    # here from mixture h and s, independently of the three-line form in the engine
    t, pc = p.t_cyl_k, p.p_cyl_bar * 1e5
    f_i = np.broadcast_to(env.mole_fractions, f_e.shape)
    n_i = nu_i.sum(axis=-1)
    g_air = n_i * (th.mixture_enthalpy_molar(t, f_i) - t * th.mixture_entropy_molar(t, pc, f_i))
    g_exh = n_e * (th.mixture_enthalpy_molar(t, f_e) - t * th.mixture_entropy_molar(t, pc, f_e))
    expected = -(t0 / t) * n_f * (fuel.gibbs_molar(t) + g_air - g_exh)
    np.testing.assert_allclose(p.x_comb_w, expected, rtol=1e-9)


def test_rated_point_looks_like_a_heavy_duty_diesel():
    r = _rated()
    assert bool(r.feasible)
    assert float(r.p_eng_w) == pytest.approx(CFG.engine.rated_power_w, rel=1e-3)
    assert 0.15 <= float(r.q_cyl_w / r.p_fuel_w) <= 0.35
    assert 600.0 <= float(r.t_exh_k) <= 900.0


def test_wall_heat_share_is_larger_at_idle_and_low_speed_than_at_rated():
    rated = _rated()
    share_rated = float(rated.q_cyl_w / rated.p_fuel_w)
    idle = ENGINE.evaluate(W[0], 0.0)
    full = ENGINE.evaluate(W, ENGINE.full_load_torque_nm(W))
    assert float(idle.q_cyl_w / idle.p_fuel_w) > 1.3 * share_rated
    share_full = full.q_cyl_w / full.p_fuel_w
    assert np.all(np.diff(share_full) < 0.0)  # falls with speed along full load
    assert share_full[0] > 1.5 * share_rated


def test_lambda_on_the_full_load_curve_and_at_idle():
    full = ENGINE.evaluate(W, ENGINE.full_load_torque_nm(W))
    assert np.all((full.lambda_ >= 1.4) & (full.lambda_ <= 1.8))
    idle = ENGINE.evaluate(W[0], 0.0)
    assert float(idle.lambda_) > 10.0


def test_peak_brake_efficiency(engine_map):
    eta = np.where(engine_map.feasible, engine_map.p_eng_w / engine_map.p_fuel_w, 0.0)
    assert 0.40 <= eta.max() <= 0.45


def test_destruction_and_outgoing_transfers_are_nonpositive(engine_map):
    f = engine_map.feasible
    assert f.sum() > 20000
    for name in ("x_comb_w", "x_fric_w", "x_others_w", "x_work_w", "x_heat_w", "x_exh_w"):
        assert np.all(getattr(engine_map, name)[f] <= 0.0), name
    assert np.all(engine_map.x_fuel_w[f] > 0.0)
    assert np.all(engine_map.x_intake_w[f] >= 0.0)
    assert np.all(engine_map.x_dest_w[f] < 0.0)


def test_mean_in_cylinder_state_is_physical(engine_map):
    f = engine_map.feasible
    assert np.all(engine_map.t_cyl_k[f] > CFG.engine.wall_temp_k)
    assert np.all(engine_map.t_cyl_k[f] < 3000.0)
    assert np.all(engine_map.p_cyl_bar[f] > 1.0)
    assert np.all(engine_map.t_exh_k[f] > ENGINE.t0_k)


def test_fuel_heat_and_exhaust_rise_with_torque(engine_map):
    f = engine_map.feasible
    for name in ("fuel_g_s", "q_cyl_w", "t_cyl_k", "x_heat_w"):
        arr = getattr(engine_map, name)
        step = np.diff(arr, axis=1)
        both = f[:, 1:] & f[:, :-1]
        sign = -1.0 if name == "x_heat_w" else 1.0
        assert np.all(sign * step[both] > 0.0), name


def test_in_cylinder_temperature_falls_with_speed_at_constant_power(power_lines):
    # Appendix C, Fig. 26 (above the lightest loads, where friction sets the fuel per cycle)
    for p, line in power_lines.items():
        t = line.t_cyl_k[line.feasible]
        assert t.size >= 2, p
        assert np.all(np.diff(t) < 0.0), p


def test_min_heat_exergy_lies_at_higher_speed_than_min_fuel(power_lines):
    # Figs. 7-9: the heat-exergy operating line runs at higher speeds than the fuel one
    higher = 0
    for line in power_lines.values():
        ok = line.feasible
        i_fuel = np.argmin(np.where(ok, line.fuel_g_s, np.inf))
        i_heat = np.argmin(np.where(ok, -line.x_heat_w, np.inf))
        higher += RPM[i_heat] > RPM[i_fuel]
    assert higher >= 0.8 * len(power_lines)


def test_engine_heat_exergy_exceeds_the_generators_largest(engine_map):
    # §4: min |X_heat,eng| (paper: 2.4 kW) > max |X_heat,gen| (1.5 kW)
    f = engine_map.feasible
    assert f[0, 0] and engine_map.torque_nm[0, 0] == 0.0
    assert np.min(-engine_map.x_heat_w[f]) > 1.5e3


def test_willans_fuel_and_fmep_friction_are_one_mechanism():
    w = np.array([1200.0, 1500.0, 1800.0, 2100.0]) * RPM_TO_RAD_S
    p = ENGINE.evaluate(w, 500.0)
    np.testing.assert_allclose(p.x_fric_w, -p.p_fric_w)
    e = np.array(CFG.engine.willans_efficiency)
    np.testing.assert_allclose(p.p_fuel_w, (p.p_eng_w + p.p_fric_w) / e, rtol=1e-12)
    np.testing.assert_allclose(p.p_fric_w, [7.0e3, 12.6e3, 16.1e3, 21.2e3], atol=1.2e3)
    np.testing.assert_allclose(p.x_fuel_w, ENGINE.fuel.exergy_factor * p.p_fuel_w)
    np.testing.assert_allclose(p.fuel_g_s * 1e-3 * CFG.engine.lhv_j_per_kg, p.p_fuel_w)


def test_exhaust_composition_balances_atoms():
    lam = np.array([1.2, 1.6, 25.0])
    nu_i, f_e, nu_e = ENGINE._exhaust_moles(lam)
    np.testing.assert_allclose(f_e.sum(axis=-1), 1.0)
    np.testing.assert_allclose(f_e, ENGINE.exhaust_mole_fractions(lam))
    x, y = ENGINE.fuel.x, ENGINE.fuel.y
    carbon = nu_e[:, th.CO2] - nu_i[:, th.CO2]
    hydrogen = 2 * (nu_e[:, th.H2O] - nu_i[:, th.H2O])
    oxygen = (2 * nu_e[:, th.O2] + 2 * nu_e[:, th.CO2] + nu_e[:, th.H2O]) - (
        2 * nu_i[:, th.O2] + 2 * nu_i[:, th.CO2] + nu_i[:, th.H2O]
    )
    np.testing.assert_allclose(carbon, x)
    np.testing.assert_allclose(hydrogen, y)
    np.testing.assert_allclose(oxygen, 0.0, atol=1e-9)
    np.testing.assert_allclose(nu_e[:, th.O2] / nu_i[:, th.O2], 1.0 - 1.0 / lam)
    with pytest.raises(ValueError, match="lambda > 1"):
        ENGINE.exhaust_mole_fractions(0.9)


def test_full_load_curve_and_feasibility():
    tau = ENGINE.full_load_torque_nm(W)
    assert np.all(tau > 0.0)
    table = np.interp(RPM, CFG.engine.full_load_speed_rpm, CFG.engine.full_load_torque_nm)
    assert np.all(tau <= table * (1 + 1e-12))
    assert np.all(W * tau <= ENGINE.max_power_w * (1 + 1e-9))
    assert np.all(ENGINE.full_load_torque_nm(np.array([700.0, 2200.0]) * RPM_TO_RAD_S) == 0.0)
    lo, hi = ENGINE.speed_range_rad_s
    assert lo == pytest.approx(800 * RPM_TO_RAD_S) and hi == pytest.approx(2100 * RPM_TO_RAD_S)
    w = 1500 * RPM_TO_RAD_S
    ok = ENGINE.is_feasible(
        np.array([w, w, w, 700 * RPM_TO_RAD_S, 2200 * RPM_TO_RAD_S]),
        np.array([0.0, 1550.0, 1560.0, 100.0, 100.0]),
    )
    assert ok.tolist() == [True, True, False, False, False]
    assert not ENGINE.is_feasible(w, -1.0)


def test_infeasible_points_are_flagged_and_finite():
    w = np.array([500.0, 1500.0, 1500.0, 3000.0]) * RPM_TO_RAD_S
    tau = np.array([500.0, -50.0, 5000.0, 500.0])
    p = ENGINE.evaluate(w, tau)
    assert not p.feasible.any()
    for f in fields(p):
        assert np.all(np.isfinite(getattr(p, f.name))), f.name
    np.testing.assert_allclose(p.speed_rpm, w / RPM_TO_RAD_S)  # the request is echoed
    np.testing.assert_allclose(p.torque_nm, tau)
    assert np.max(np.abs(p.energy_residual_w())) < 1e-6
    assert np.max(np.abs(p.exergy_residual_w())) < 1e-6


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_input_is_refused(bad):
    with pytest.raises(ValueError, match="torque_nm must be finite"):
        ENGINE.evaluate(150.0, np.array([100.0, bad]))
    with pytest.raises(ValueError, match="speed_rad_s must be finite"):
        ENGINE.evaluate(bad, 100.0)


def test_vectorized_equals_pointwise(engine_map):
    rng = np.random.default_rng(7)
    idx = list(zip(rng.integers(0, 131, 12), rng.integers(0, 200, 12), strict=True))
    idx += [(0, 0), (130, 199), (64, 100)]
    for i, j in idx:
        one = ENGINE.evaluate(W[i], engine_map.torque_nm[i, j])
        for f in fields(one):
            got, want = getattr(one, f.name), getattr(engine_map, f.name)[i, j]
            assert got.shape == ()
            assert got == pytest.approx(want, rel=1e-9, abs=1e-9), (f.name, i, j)


def test_shapes_broadcast():
    p = ENGINE.evaluate(np.full((3, 1), 150.0), np.linspace(0.0, 900.0, 4)[None, :])
    for f in fields(p):
        assert getattr(p, f.name).shape == (3, 4), f.name
    assert ENGINE.evaluate(150.0, 300.0).t_cyl_k.shape == ()
    assert ENGINE.evaluate(np.empty(0), np.empty(0)).q_cyl_w.shape == (0,)


def test_table_columns_use_the_csv_names(engine_map):
    d = engine_map.as_dict()
    assert list(d) == CSV_COLUMNS
    frame = engine_map.to_frame()
    assert list(frame.columns) == CSV_COLUMNS
    assert len(frame) == 131 * 200
    assert frame["lambda"].iloc[0] == engine_map.lambda_[0, 0]


def test_crank_resolution_is_converged():
    w = np.array([800.0, 1200.0, 2100.0]) * RPM_TO_RAD_S
    tau = np.array([0.0, 800.0, 1182.0])
    coarse = ENGINE.evaluate(w, tau)
    fine = DieselEngine(CFG.engine, CFG.reference, n_crank=576).evaluate(w, tau)
    np.testing.assert_allclose(coarse.q_cyl_w, fine.q_cyl_w, rtol=5e-3)
    np.testing.assert_allclose(coarse.t_cyl_k, fine.t_cyl_k, rtol=2e-3)


def test_calibration_is_a_config_matter():
    hotter = CFG.engine.model_copy(update={"woschni_scale": 2.0 * CFG.engine.woschni_scale})
    base = _rated()
    more = DieselEngine(hotter, CFG.reference).evaluate(
        CFG.engine.speed_max_rpm * RPM_TO_RAD_S, float(base.torque_nm)
    )
    assert float(more.q_cyl_w) > 1.5 * float(base.q_cyl_w)
    assert float(more.t_exh_k) < float(base.t_exh_k)  # the first law moves the rest
    with pytest.raises(ValueError, match="n_crank"):
        DieselEngine(CFG.engine, CFG.reference, n_crank=4)


@settings(max_examples=30, deadline=None)
@given(rpm=st.floats(800.0, 2100.0), load=st.floats(0.0, 1.0))
def test_balances_and_signs_hold_anywhere_in_the_envelope(rpm, load):
    w = rpm * RPM_TO_RAD_S
    p = ENGINE.evaluate(w, load * ENGINE.full_load_torque_nm(w))
    assert bool(p.feasible)
    assert abs(float(p.energy_residual_w())) <= 1e-9 * float(p.p_fuel_w)
    assert abs(float(p.exergy_residual_w())) <= 1e-9 * float(p.x_fuel_w)
    for name in ("x_comb_w", "x_fric_w", "x_others_w", "x_heat_w", "x_exh_w"):
        assert float(getattr(p, name)) < 0.0, name
    assert float(p.lambda_) > 1.0 and float(p.t_exh_k) > ENGINE.t0_k
