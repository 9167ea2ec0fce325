"""Traction motor: envelope, Eq. (2), thermal model and exergy balance (Eq. 4)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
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


def test_electrical_power_is_mechanical_plus_losses_and_eq2_holds() -> None:
    w, tau = _grid()
    pt = MOT.operate(w, tau)
    assert np.allclose(pt.p_elec_w, pt.p_mech_w + pt.p_loss_w, rtol=0, atol=1e-9)
    assert np.allclose(pt.p_loss_w, pt.p_scl_w + pt.p_iron_w + pt.p_fric_w)
    motoring, braking = pt.p_mech_w > 0, pt.p_mech_w < 0
    assert np.allclose(pt.p_elec_w[motoring], pt.p_mech_w[motoring] / pt.efficiency[motoring])
    assert np.allclose(pt.p_elec_w[braking], pt.p_mech_w[braking] * pt.efficiency[braking])
    assert np.all(pt.efficiency <= 1.0)
    assert np.all(pt.efficiency[motoring] > 0.0)


def test_peak_efficiency_is_about_95_percent() -> None:
    w, tau = _grid()
    eta = MOT.operate(w, np.abs(tau)).efficiency
    assert 0.94 <= eta.max() <= 0.97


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


@given(t_c=st.floats(-20.0, 150.0), p_loss=st.floats(0.0, 20e3))
def test_exergy_balance_closes_at_any_temperature(t_c: float, p_loss: float) -> None:
    t = t_c + 273.15
    x = MOT.exergy(t, p_loss)
    # P_elec,in - P_mech,out = P_loss
    residual = p_loss + x["x_heat_w"] + x["x_dest_w"] - x["x_stored_w"]
    assert abs(residual) <= 1e-9 * max(1.0, p_loss)
    assert x["x_dest_w"] <= 0.0
    assert x["x_heat_w"] <= 0.0


def test_thermal_steady_state_and_signs() -> None:
    h = CFG.motor.heat_transfer_coeff_w_per_k
    t_ss = CFG.reference.t0_k + 2000.0 / h
    assert MOT.temperature_rate_k_per_s(t_ss, 2000.0) == pytest.approx(0.0, abs=1e-12)
    assert MOT.temperature_rate_k_per_s(CFG.reference.t0_k, 2000.0) > 0.0
    assert MOT.temperature_rate_k_per_s(t_ss + 10.0, 2000.0) < 0.0
    assert MOT.exergy(CFG.reference.t0_k, 0.0)["x_heat_w"] == 0.0


def test_thermal_inputs_are_checked() -> None:
    with pytest.raises(ValueError, match="kelvin"):
        MOT.exergy(-5.0, 10.0)
    with pytest.raises(ValueError, match="p_loss_w"):
        MOT.temperature_rate_k_per_s(300.0, -1.0)
