"""Traction motor: envelope, Eq. (2), thermal model and exergy balance (Eq. 4)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from exms_gym.components.motor import RPM_TO_RAD_S, TractionMotor
from exms_gym.config import load_vehicle_config

CFG = load_vehicle_config()
MOT = TractionMotor(CFG.motor, CFG.vehicle, CFG.reference)
W_MAX = MOT.max_speed_rad_s


def _grid() -> tuple[np.ndarray, np.ndarray]:
    w = np.linspace(0.0, W_MAX, 121)[:, None]
    frac = np.linspace(-1.0, 1.0, 81)[None, :]
    return w, frac * MOT.max_torque_nm(w)


def test_hub_ratio_maps_top_vehicle_speed_to_top_motor_speed() -> None:
    v_top = CFG.vehicle.top_speed_kmh / 3.6
    assert MOT.motor_speed_rad_s(v_top) == pytest.approx(W_MAX, rel=1e-12)
    assert MOT.hub_ratio > 1.0


def test_envelope_constant_torque_then_constant_power() -> None:
    w = np.linspace(1.0, W_MAX, 500)
    tau = MOT.max_torque_nm(w)
    below = w <= MOT.base_speed_rad_s
    assert np.all(tau[below] == CFG.motor.max_torque_nm)
    assert np.allclose(w[~below] * tau[~below], CFG.motor.rated_power_w, rtol=1e-12)
    assert np.all(np.diff(tau) <= 0.0)
    assert MOT.max_torque_nm(1.01 * W_MAX) == 0.0


# Hand calculation from the config's loss coefficients (k_cu 0.0173, k_fe 0.33,
# k_fr 0.00687), at the base speed omega_b = 95,000/450 = 211.111 rad/s and 450 N m:
#   P_SCL  = 0.0173 * 450^2            = 3503.25 W
#   P_iron = 0.33 * 211.111^1.5        = 0.33 * 3067.373 = 1012.233 W
#   P_fric = 0.00687 * 211.111^2       =  306.181 W
#   P_loss = 4821.665 W; eta_motoring = 95,000/99,821.665 = 0.951697,
#   eta_braking = (95,000 - 4,821.665)/95,000 = 0.949246
# and at 3,000 rpm (314.159 rad/s) and zero torque: P_iron = 0.33 * 5568.328 = 1837.548 W,
# P_fric = 0.00687 * 98696.04 = 678.042 W.
HAND_BASE_W = (3503.25, 1012.233, 306.181)


def test_config_carries_the_loss_coefficients_of_the_hand_calculation() -> None:
    m = CFG.motor
    assert (m.copper_loss_w_per_nm2, m.iron_loss_w_per_rad_s_1p5) == (0.0173, 0.33)
    assert m.friction_loss_w_per_rad2_s2 == 0.00687
    assert (m.rated_power_w, m.max_torque_nm) == (95000.0, 450.0)
    assert (m.thermal_capacity_j_per_k, m.heat_transfer_coeff_w_per_k) == (29126.0, 54.64)


def test_losses_and_efficiency_at_hand_calculated_points() -> None:
    w_b = MOT.base_speed_rad_s
    assert w_b == pytest.approx(211.111, rel=1e-5)
    pt = MOT.operate(np.array([w_b, w_b]), np.array([450.0, -450.0]))
    for got, want in zip((pt.p_scl_w, pt.p_iron_w, pt.p_fric_w), HAND_BASE_W, strict=True):
        np.testing.assert_allclose(got, want, rtol=2e-6)
    np.testing.assert_allclose(pt.p_loss_w, 4821.665, rtol=2e-6)
    # Eq. (2), motoring and braking: electrical power at the terminals
    np.testing.assert_allclose(pt.p_elec_w, [99821.665, -90178.335], rtol=1e-7)
    np.testing.assert_allclose(pt.efficiency, [0.951697, 0.949246], atol=1e-6)
    idle = MOT.operate(3000.0 * RPM_TO_RAD_S, 0.0)
    assert float(idle.p_scl_w) == 0.0
    assert float(idle.p_iron_w) == pytest.approx(1837.548, rel=2e-6)
    assert float(idle.p_fric_w) == pytest.approx(678.042, rel=2e-6)
    assert float(idle.p_elec_w) == pytest.approx(2515.590, rel=2e-6)  # drawn at no torque
    assert float(idle.efficiency) == 0.0


def test_eq2_over_the_envelope_from_the_config_loss_formula() -> None:
    # the hand formula of the points above, with the config's coefficients, on the grid
    m = CFG.motor
    w, tau = _grid()
    loss = (
        m.copper_loss_w_per_nm2 * tau**2
        + m.iron_loss_w_per_rad_s_1p5 * w**1.5
        + m.friction_loss_w_per_rad2_s2 * w**2
    )
    p_mech = w * tau
    pt = MOT.operate(w, tau)
    np.testing.assert_allclose(pt.p_loss_w, np.broadcast_to(loss, tau.shape), rtol=1e-12)
    np.testing.assert_allclose(pt.p_elec_w, p_mech + loss, rtol=1e-12, atol=1e-9)
    motoring, braking = p_mech > 0, p_mech < 0
    loss = np.broadcast_to(loss, tau.shape)
    eta_m = p_mech[motoring] / (p_mech[motoring] + loss[motoring])
    eta_b = (np.abs(p_mech[braking]) - loss[braking]) / np.abs(p_mech[braking])
    np.testing.assert_allclose(pt.efficiency[motoring], eta_m, rtol=1e-12)
    np.testing.assert_allclose(pt.efficiency[braking], eta_b, rtol=1e-12)
    assert np.all(pt.efficiency[p_mech == 0] == 0.0)
    assert np.all(pt.efficiency <= 1.0) and np.all(pt.efficiency[motoring] > 0.0)


def test_peak_efficiency_is_the_loss_models_and_lies_on_the_power_envelope() -> None:
    # The loss model's peak is 95.898 % at 2,793 rpm on the constant-power envelope
    # (tau = 95 kW/omega; minimize_scalar of the hand formula over omega gives 0.958981);
    # the grid's 121 x 81 points find it to 1e-6. +-3e-4 holds that figure: iron or copper
    # loss x1.1 moves the peak by -1.6e-3, friction x1.1 by -6e-4 (the config documents
    # about 96 %, 95.9 %).
    w, tau = _grid()
    eta = MOT.operate(w, np.abs(tau)).efficiency
    assert eta.max() == pytest.approx(0.95898, abs=3e-4)
    i = np.unravel_index(np.argmax(eta), eta.shape)
    assert float(w[i[0], 0]) == pytest.approx(292.46, rel=0.02)
    assert np.abs(tau)[i] == pytest.approx(float(MOT.max_torque_nm(w[i[0], 0])))


@given(w=st.floats(1.0, 600.0), f1=st.floats(0.01, 1.0), f2=st.floats(0.01, 1.0))
def test_losses_rise_with_torque_magnitude(w: float, f1: float, f2: float) -> None:
    lo, hi = sorted((f1, f2))
    tmax = float(MOT.max_torque_nm(w))
    assert MOT.operate(w, hi * tmax).p_loss_w >= MOT.operate(w, lo * tmax).p_loss_w
    assert MOT.operate(w, -hi * tmax).p_loss_w == MOT.operate(w, hi * tmax).p_loss_w


def test_losses_rise_with_speed_at_fixed_torque() -> None:
    w = np.linspace(0.0, MOT.base_speed_rad_s, 50)
    assert np.all(np.diff(MOT.operate(w, 100.0).p_loss_w) > 0.0)


@pytest.mark.parametrize(
    ("w", "tau", "word"),
    [
        (100.0, 1.01 * 450.0, "envelope"),
        (1.01 * 6000 * RPM_TO_RAD_S, 10.0, "envelope"),
        (np.nan, 1.0, "speed_rad_s"),
        (10.0, np.inf, "torque_nm"),
    ],
)
def test_operate_refuses_points_outside_the_envelope(w: float, tau: float, word: str) -> None:
    with pytest.raises(ValueError, match=word):
        MOT.operate(w, tau)


def _body_exergy_j(t_k: float) -> float:
    """Thermal exergy of the motor's lumped mass at T: C ((T - T0) - T0 ln(T/T0))."""
    t0, c = CFG.reference.t0_k, CFG.motor.thermal_capacity_j_per_k
    return c * ((t_k - t0) - t0 * np.log(t_k / t0))


@settings(max_examples=40)
@given(
    t_c=st.floats(-20.0, 150.0),
    rpm=st.one_of(st.just(0.0), st.floats(1.0, 6000.0)),
    load=st.floats(-1.0, 1.0),
)
def test_exergy_terms_match_an_entropy_balance_of_the_motor(t_c, rpm, load) -> None:
    """Eq. (4) against an independent derivation from the lumped thermal body.

    Heat h (T0 - T) crosses the boundary at the body temperature T, so its exergy is the
    Carnot factor (1 - T0/T) times it; the entropy balance C dT/dt / T = Q/T + S_gen gives
    the entropy generated, and X_dest = -T0 S_gen (Gouy-Stodola); the stored term is the
    rate of change of the body's thermal exergy C((T - T0) - T0 ln(T/T0)), here a central
    difference along the model's own dT/dt. With P_elec - P_mech from an operating point
    the four terms must balance.
    """
    t0, h = CFG.reference.t0_k, CFG.motor.heat_transfer_coeff_w_per_k
    c = CFG.motor.thermal_capacity_j_per_k
    w = rpm * RPM_TO_RAD_S
    pt = MOT.operate(w, load * float(MOT.max_torque_nm(w)))
    p_in = float(pt.p_elec_w - pt.p_mech_w)  # electrical in minus mechanical out
    t = t_c + 273.15
    x = MOT.exergy(t, float(pt.p_loss_w))
    rate = float(MOT.temperature_rate_k_per_s(t, float(pt.p_loss_w)))
    q = h * (t0 - t)
    assert c * rate == pytest.approx(q + p_in, rel=1e-12, abs=1e-9)  # first law of the body
    s_gen = c * rate / t - q / t
    scale = max(p_in, 1.0)
    assert float(x["x_heat_w"]) == pytest.approx((1.0 - t0 / t) * q, rel=1e-12, abs=1e-12)
    assert float(x["x_dest_w"]) == pytest.approx(-t0 * s_gen, rel=1e-9, abs=1e-9 * scale)
    dt = 1e-3 / max(abs(rate), 1e-3)
    stored = (_body_exergy_j(t + rate * dt) - _body_exergy_j(t - rate * dt)) / (2 * dt)
    assert float(x["x_stored_w"]) == pytest.approx(stored, rel=1e-6, abs=1e-6 * scale)
    residual = p_in + (1.0 - t0 / t) * q - t0 * s_gen - stored
    assert abs(residual) <= 1e-6 * scale
    assert float(x["x_dest_w"]) <= 0.0 and float(x["x_heat_w"]) <= 0.0


def test_thermal_steady_state_and_signs() -> None:
    h = CFG.motor.heat_transfer_coeff_w_per_k
    t_ss = CFG.reference.t0_k + 2000.0 / h
    assert MOT.temperature_rate_k_per_s(t_ss, 2000.0) == pytest.approx(0.0, abs=1e-12)
    assert MOT.temperature_rate_k_per_s(CFG.reference.t0_k, 2000.0) > 0.0
    assert MOT.temperature_rate_k_per_s(t_ss + 10.0, 2000.0) < 0.0
    assert MOT.exergy(CFG.reference.t0_k, 0.0)["x_heat_w"] == 0.0
    # by hand, at 75 °C with 2 kW of losses: (54.64 (25 - 75) + 2000)/29126 = -0.0251322 K/s
    assert MOT.temperature_rate_k_per_s(348.15, 2000.0) == pytest.approx(-0.0251322, rel=1e-5)
    assert MOT.heat_flow_w(348.15) == pytest.approx(-2732.0, rel=1e-12)


def test_thermal_inputs_are_checked() -> None:
    with pytest.raises(ValueError, match="kelvin"):
        MOT.exergy(-5.0, 10.0)
    with pytest.raises(ValueError, match="p_loss_w"):
        MOT.temperature_rate_k_per_s(300.0, -1.0)
