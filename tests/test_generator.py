"""Induction generator: circuit balances, solves, limits, thermal model and exergy."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from exms_gym.components.generator import GeneratorPoint, InductionGenerator
from exms_gym.config import load_vehicle_config

RPM = np.pi / 30.0


@pytest.fixture(scope="module")
def cfg():
    return load_vehicle_config()


@pytest.fixture(scope="module")
def gen(cfg):
    return InductionGenerator(cfg.generator, cfg.reference)


@pytest.fixture(scope="module")
def grid(gen):
    """Speed x power x temperature over the engine's range and the winding's."""
    speed = np.linspace(800.0, 2100.0, 14)[:, None, None] * RPM
    p = np.linspace(0.0, 268e3, 28)[None, :, None]
    temp = np.array([25.0, 70.0, 130.0])[None, None, :] + 273.15
    return speed, p, temp, gen.at_electrical_power(speed, p, temp)


def test_point_fields_share_the_broadcast_shape(grid):
    *_, pt = grid
    for f in dataclasses.fields(GeneratorPoint):
        arr = getattr(pt, f.name)
        assert arr.shape == (14, 28, 3), f.name
        assert np.all(np.isfinite(arr)), f.name


def test_electrical_power_is_met_where_feasible(grid):
    _, p, _, pt = grid
    target = np.broadcast_to(p, pt.p_elec_w.shape)
    assert pt.feasible.mean() > 0.9
    np.testing.assert_allclose(pt.p_elec_w[pt.feasible], target[pt.feasible], rtol=1e-9, atol=1e-6)


def test_energy_balance_closes(grid):
    *_, pt = grid
    losses = pt.p_scl_w + pt.p_rcl_w + pt.p_iron_w + pt.p_fric_w
    np.testing.assert_allclose(pt.p_loss_w, losses, rtol=1e-14)
    residual = pt.p_mech_w - pt.p_elec_w - losses
    assert np.max(np.abs(residual) / pt.p_mech_w) < 1e-11


def test_generator_branch_and_signs(grid, gen):
    speed, _, _, pt = grid
    f = pt.feasible
    assert np.all(pt.slip[f] < 0.0)
    # stator frequency below the shaft's electrical frequency, and V/f constant
    f_shaft = gen.pole_pairs * np.broadcast_to(speed, pt.slip.shape) / (2 * np.pi)
    assert np.all(pt.frequency_hz[f] < f_shaft[f])
    v_per_hz = gen.cfg.nominal_line_voltage_v / np.sqrt(3) / gen.cfg.nominal_frequency_hz
    np.testing.assert_allclose(pt.v_phase_v / pt.frequency_hz, v_per_hz, rtol=1e-12)
    for name in ("p_scl_w", "p_rcl_w", "p_iron_w", "p_fric_w", "i1_a", "i2_a"):
        assert np.all(getattr(pt, name) > 0.0), name


def test_efficiency_in_unit_interval_and_peak(grid):
    _, p, temp, pt = grid
    pos = pt.feasible & (np.broadcast_to(p, pt.p_elec_w.shape) > 0)
    assert np.all((pt.efficiency[pos] > 0.0) & (pt.efficiency[pos] < 1.0))
    at_25c = np.broadcast_to(temp == 298.15, pt.feasible.shape) & pt.feasible
    peak = pt.efficiency[at_25c].max()
    assert 0.92 < peak < 0.97


def test_zero_output_still_draws_the_losses(gen):
    pt = gen.at_electrical_power(1800 * RPM, 0.0, 298.15)
    assert pt.feasible
    assert abs(float(pt.p_elec_w)) < 1e-6
    assert float(pt.p_mech_w) == pytest.approx(float(pt.p_loss_w), rel=1e-12)
    assert float(pt.p_mech_w) > 0.0 and float(pt.efficiency) == pytest.approx(0.0, abs=1e-12)


def test_friction_reading_viscous_torque(gen):
    pt = gen.at_electrical_power(1800 * RPM, 100e3, 298.15)
    assert float(pt.p_fric_w) == pytest.approx(2.25e3, rel=0.03)  # c·ω², ≈ 2.3 kW
    pt2 = gen.at_electrical_power(900 * RPM, 100e3, 298.15)
    assert float(pt.p_fric_w) / float(pt2.p_fric_w) == pytest.approx(4.0, rel=1e-12)


def test_losses_rise_with_temperature(gen):
    speed = np.linspace(1000.0, 2100.0, 6)[:, None] * RPM
    p = np.linspace(20e3, 250e3, 6)[None, :]
    cold = gen.at_electrical_power(speed, p, 298.15)
    hot = gen.at_electrical_power(speed, p, 403.15)
    both = cold.feasible & hot.feasible
    assert both.all()
    assert np.all(hot.p_loss_w > cold.p_loss_w)
    assert np.all(hot.p_scl_w + hot.p_rcl_w > cold.p_scl_w + cold.p_rcl_w)
    r1c, r2c = gen.resistances_ohm(298.15)
    r1h, r2h = gen.resistances_ohm(403.15)
    assert r1h / r1c == pytest.approx(1 + gen.cfg.copper_temp_coeff_per_k * 105.0)
    assert r2h / r2c == pytest.approx(r1h / r1c)


def test_two_solves_agree(grid, gen):
    speed, _, temp, pt = grid
    back = gen.at_shaft_torque(speed, pt.torque_nm, temp)
    f = pt.feasible
    assert np.all(back.feasible[f])
    np.testing.assert_allclose(back.p_elec_w[f], pt.p_elec_w[f], rtol=1e-8, atol=1e-4)
    np.testing.assert_allclose(back.slip[f], pt.slip[f], rtol=1e-7, atol=1e-12)
    np.testing.assert_allclose(back.torque_nm[f], pt.torque_nm[f], rtol=1e-10)


def test_one_point_at_a_time_equals_grid(grid, gen):
    speed, p, temp, pt = grid
    for i, j, k in [(0, 5, 0), (3, 27, 2), (7, 0, 1), (13, 20, 2), (10, 14, 0)]:
        one = gen.at_electrical_power(speed[i, 0, 0], p[0, j, 0], temp[0, 0, k])
        assert one.p_elec_w.shape == ()
        assert bool(one.feasible) == bool(pt.feasible[i, j, k])
        for name in ("slip", "p_mech_w", "p_elec_w", "p_loss_w", "i1_a", "efficiency"):
            np.testing.assert_allclose(
                getattr(one, name), getattr(pt, name)[i, j, k], rtol=1e-9, atol=1e-9
            )


def test_breakdown_marks_infeasible_with_finite_values(gen):
    speed = np.array([800.0, 1200.0, 2100.0]) * RPM
    p_max = gen.max_electrical_power_w(speed, 298.15)
    assert np.all(np.diff(p_max) > 0)  # more speed, more flux-limited power at V/f
    below = gen.at_electrical_power(speed, 0.999 * p_max, 298.15)
    above = gen.at_electrical_power(speed, 1.001 * p_max, 298.15)
    assert below.feasible.all() and not above.feasible.any()
    for f in dataclasses.fields(GeneratorPoint):
        assert np.all(np.isfinite(getattr(above, f.name))), f.name
    np.testing.assert_allclose(above.p_elec_w, p_max, rtol=1e-12)


def test_breakdown_is_the_maximum_over_the_torque_branch(gen):
    speed = np.array([800.0, 1500.0, 2100.0])[:, None] * RPM
    tau_max = gen.max_shaft_torque_nm(speed[:, 0], 330.0)
    tau = np.linspace(0.0, 1.0, 4001)[None, :] * tau_max[:, None]
    tau = np.maximum(tau, gen.c_fric * speed)  # the branch starts at the friction torque
    pts = gen.at_shaft_torque(speed, tau, 330.0)
    assert pts.feasible.all()
    p_max = gen.max_electrical_power_w(speed[:, 0], 330.0)
    dense_max = pts.p_elec_w.max(axis=1)
    assert np.all(dense_max <= p_max * (1 + 1e-10))
    assert np.all(dense_max >= p_max * (1 - 1e-4))
    # torque rises along the branch, and so do the losses
    assert np.all(np.diff(pts.p_mech_w, axis=1) >= 0)
    beyond = gen.at_shaft_torque(speed[:, 0], 1.001 * tau_max, 330.0)
    assert not beyond.feasible.any()


def test_torque_below_friction_is_motoring_and_infeasible(gen):
    w = 1500 * RPM
    pt = gen.at_shaft_torque(w, [0.0, 0.5 * gen.c_fric * w, gen.c_fric * w], 298.15)
    assert pt.feasible.tolist() == [False, False, True]
    assert np.all(np.isfinite(pt.p_elec_w))


def test_exergy_balance_closes_at_any_temperature(grid, gen):
    _, _, temp, pt = grid
    x = gen.exergy(pt, temp)
    residual = x["x_shaft_w"] + x["x_work_w"] + x["x_heat_w"] + x["x_dest_w"] - x["x_stored_w"]
    assert np.max(np.abs(residual) / pt.p_mech_w) < 1e-12
    assert np.all(x["x_dest_w"] < 0.0)
    assert np.all(x["x_heat_w"] <= 0.0)  # the winding is at or above T0: heat leaves
    np.testing.assert_allclose(x["x_shaft_w"], pt.p_mech_w)
    np.testing.assert_allclose(x["x_work_w"], -pt.p_elec_w)


def test_exergy_balance_closes_at_steady_temperature(gen):
    speed = np.linspace(900.0, 2100.0, 5)[:, None] * RPM
    p = np.linspace(0.0, 60e3, 5)[None, :]
    temp = np.full((5, 5), 298.15)
    for _ in range(40):  # the steady temperature depends on the losses, and back
        pt = gen.at_electrical_power(speed, p, temp)
        temp = gen.steady_temperature_k(pt.p_loss_w)
    pt = gen.at_electrical_power(speed, p, temp)
    np.testing.assert_allclose(temp, gen.steady_temperature_k(pt.p_loss_w), rtol=1e-12)
    np.testing.assert_allclose(gen.temperature_rate_k_per_s(temp, pt.p_loss_w), 0.0, atol=1e-9)
    x = gen.exergy(pt, temp)
    assert np.max(np.abs(x["x_stored_w"])) < 1e-4
    residual = x["x_shaft_w"] + x["x_work_w"] + x["x_heat_w"] + x["x_dest_w"]
    assert np.max(np.abs(residual)) < 1e-3


def test_largest_heat_exergy_below_t_max(gen):
    temp = np.linspace(gen.t0_k, gen.t_max_k, 1001)
    pt = gen.at_electrical_power(1800 * RPM, 100e3, temp)
    x_heat = gen.exergy(pt, temp)["x_heat_w"]
    largest = np.abs(x_heat).max()
    t0, tm, h = gen.t0_k, gen.t_max_k, gen.h
    assert largest == pytest.approx((1 - t0 / tm) * h * (tm - t0), rel=1e-12)
    assert largest == pytest.approx(1.5e3, rel=0.05)
    assert np.all(np.diff(np.abs(x_heat)) > 0)


def test_thermal_model(gen):
    assert float(gen.heat_flow_w(gen.t0_k)) == 0.0
    assert float(gen.heat_flow_w(350.0)) < 0.0
    rate = gen.temperature_rate_k_per_s(gen.t0_k, 5e3)
    assert float(rate) == pytest.approx(5e3 / gen.c_th)
    t_ss = gen.steady_temperature_k(5e3)
    assert float(gen.temperature_rate_k_per_s(t_ss, 5e3)) == pytest.approx(0.0, abs=1e-12)


@settings(max_examples=30, deadline=None)
@given(
    rpm=st.floats(800.0, 2100.0),
    p_kw=st.floats(0.0, 185.0),
    t_c=st.floats(0.0, 130.0),
)
def test_single_points_balance(gen, rpm, p_kw, t_c):
    pt = gen.at_electrical_power(rpm * RPM, p_kw * 1e3, t_c + 273.15)
    # the breakdown power is lowest at 800 rpm and 130 °C, about 191 kW
    assert pt.feasible
    assert float(pt.p_elec_w) == pytest.approx(p_kw * 1e3, rel=1e-9, abs=1e-6)
    residual = pt.p_mech_w - pt.p_elec_w - pt.p_loss_w
    assert abs(float(residual)) < 1e-9 * float(pt.p_mech_w)
    x = gen.exergy(pt, t_c + 273.15)
    assert float(x["x_dest_w"]) < 0.0


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"speed_rad_s": -10.0}, "speed_rad_s"),
        ({"speed_rad_s": np.nan}, "speed_rad_s"),
        ({"p_elec_w": np.nan}, "p_elec_w"),
        ({"p_elec_w": -1.0}, "p_elec_w"),
        ({"temp_k": -5.0}, "temp_k"),
        ({"temp_k": np.inf}, "temp_k"),
        ({"temp_k": 10.0}, "temp_k"),  # resistances would be negative
    ],
)
def test_bad_inputs_name_the_argument(gen, kwargs, name):
    args = {"speed_rad_s": 150.0, "p_elec_w": 1e5, "temp_k": 300.0} | kwargs
    with pytest.raises(ValueError, match=name):
        gen.at_electrical_power(**args)


def test_bad_torque_inputs(gen):
    with pytest.raises(ValueError, match="torque_nm"):
        gen.at_shaft_torque(150.0, -1.0, 300.0)
    with pytest.raises(ValueError, match="torque_nm"):
        gen.at_shaft_torque(150.0, [np.nan, 1.0], 300.0)
    with pytest.raises(ValueError, match="speed_rad_s"):
        gen.at_shaft_torque(-1.0, 100.0, 300.0)
    with pytest.raises(ValueError, match="temp_k"):
        gen.exergy(gen.at_electrical_power(150.0, 1e5, 300.0), -1.0)
    with pytest.raises(ValueError, match="p_loss_w"):
        gen.steady_temperature_k(np.nan)
