"""Battery pack: OCV and R0 data, Eq. (5) current, limits, SOC step, thermal, exergy."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from exms_gym.components.battery import BatteryPack, ocp_graphite_v, ocp_nmc811_v
from exms_gym.config import load_vehicle_config


@pytest.fixture(scope="module")
def cfg():
    return load_vehicle_config()


@pytest.fixture(scope="module")
def pack(cfg):
    return BatteryPack(cfg.battery, cfg.reference)


@pytest.fixture(scope="module")
def grid(pack):
    """SOC x terminal power between the pack's limits."""
    soc = np.linspace(0.05, 1.0, 20)[:, None]
    p_min, p_max = pack.power_limits_w(soc)
    frac = np.linspace(-1.0, 1.0, 41)[None, :]
    p = np.where(frac < 0, -frac * p_min, frac * p_max)
    return soc, p


def test_electrode_potentials_decrease_with_lithiation():
    x = np.linspace(0.0, 1.0, 2001)
    assert np.all(np.diff(ocp_graphite_v(x)) < 0)
    assert np.all(np.diff(ocp_nmc811_v(x)) < 0)


def test_ocv_rises_with_soc_and_spans_the_pack_range(pack):
    soc = np.linspace(0.0, 1.0, 10001)
    ocv = pack.ocv_pack_v(soc)
    assert np.all(np.diff(ocv) > 0)
    assert 300.0 < ocv[0] < 320.0
    assert 510.0 < ocv[-1] < 530.0
    np.testing.assert_allclose(ocv, pack.n_series * pack.ocv_cell_v(soc), rtol=1e-15)


def test_ocv_temperature_dependence(pack, cfg):
    soc = np.linspace(0.0, 1.0, 11)
    d = pack.ocv_cell_v(soc, 308.15) - pack.ocv_cell_v(soc, 298.15)
    np.testing.assert_allclose(d, 10.0 * cfg.battery.entropic_coeff_v_per_k, rtol=1e-9)
    np.testing.assert_allclose(
        pack.ocv_cell_v(soc), pack.ocv_cell_v(soc, cfg.battery.electrical_temperature_c + 273.15)
    )


def test_r0_follows_the_table_and_scales_to_the_pack(pack, cfg):
    table_soc = np.asarray(cfg.battery.r0_soc)
    np.testing.assert_allclose(pack.r0_cell_ohm(table_soc), cfg.battery.r0_cell_ohm)
    mid = 0.5 * (table_soc[:-1] + table_soc[1:])
    r = np.asarray(cfg.battery.r0_cell_ohm)
    np.testing.assert_allclose(pack.r0_cell_ohm(mid), 0.5 * (r[:-1] + r[1:]))
    np.testing.assert_allclose(pack.r0_pack_ohm(mid), 124 / 5 * pack.r0_cell_ohm(mid))
    assert 0.020 <= float(pack.r0_cell_ohm(0.5)) <= 0.030


def test_current_energy_balance_closes(pack, grid):
    soc, p = grid
    i, ok = pack.current_a(soc, p)
    assert ok.all()
    ocv, r0 = pack.ocv_pack_v(soc), pack.r0_pack_ohm(soc)
    residual = ocv * i - p - r0 * i * i
    assert np.max(np.abs(residual) / (np.abs(ocv * i) + 1.0)) < 1e-13
    assert np.all(np.sign(i) == np.sign(p))
    np.testing.assert_allclose(pack.terminal_power_w(soc, i), p, rtol=1e-12, atol=1e-8)


def test_efficiencies_in_unit_interval(pack, grid):
    soc, p = grid
    i, _ = pack.current_a(soc, p)
    chem = pack.ocv_pack_v(soc) * i
    dis, chg = p > 0, p < 0
    eta_dis = p[dis] / np.broadcast_to(chem, p.shape)[dis]
    eta_chg = np.broadcast_to(chem, p.shape)[chg] / p[chg]
    for eta in (eta_dis, eta_chg):
        assert np.all((eta > 0.0) & (eta < 1.0))


def test_too_much_power_is_flagged_with_a_finite_current(pack):
    soc = np.array([0.3, 0.6, 0.9])
    ocv, r0 = pack.ocv_pack_v(soc), pack.r0_pack_ohm(soc)
    p_mpp = ocv * ocv / (4 * r0)
    i, ok = pack.current_a(soc, 1.01 * p_mpp)
    assert not ok.any()
    np.testing.assert_allclose(i, ocv / (2 * r0))
    i, ok = pack.current_a(soc, p_mpp)
    assert ok.all()


def test_limits(pack, cfg):
    i_min, i_max = pack.current_limits_a()
    q_ah = cfg.battery.n_parallel * cfg.battery.cell_capacity_ah
    assert i_min == pytest.approx(-6.0 * q_ah) and i_max == pytest.approx(6.0 * q_ah)
    soc = np.linspace(0.4, 0.8, 9)
    p_min, p_max = pack.power_limits_w(soc)
    assert np.all(p_min < 0) and np.all(p_max > 0)
    np.testing.assert_allclose(pack.current_a(soc, p_max)[0], i_max, rtol=1e-10)
    np.testing.assert_allclose(pack.current_a(soc, p_min)[0], i_min, rtol=1e-10)
    assert np.all(np.diff(p_max) > 0)  # more SOC, more voltage, more power


def test_step_integrates_soc(pack, cfg):
    soc = 0.6
    p = np.array([-80e3, -10e3, 0.0, 10e3, 50e3, 90e3, 200e3])
    out = pack.step(soc, p, dt_s=2.0)
    i, ok = pack.current_a(soc, p)
    np.testing.assert_allclose(out.i_batt_a, i)
    np.testing.assert_allclose(out.soc_next, soc - 2.0 * i / cfg.battery.capacity_c)
    np.testing.assert_allclose(out.i_cell_a, i / 5)
    assert np.all(np.diff(out.soc_next) < 0)  # more discharge power, lower next SOC
    assert out.soc_next[2] == soc
    assert out.feasible_current.tolist() == [True] * 5 + [False, False]
    assert out.feasible_power.tolist() == [True] * 6 + [False]
    assert np.all(pack.soc_rate_per_s(i) * np.sign(i) <= 0)


def test_thermal_model(pack, cfg):
    t0 = pack.t0_k
    assert float(pack.temperature_rate_k_per_s(t0, 0.0, 0.6)) == 0.0
    assert float(pack.temperature_rate_k_per_s(t0, 20.0, 0.6)) > 0.0
    assert float(pack.temperature_rate_k_per_s(t0 + 10, 0.0, 0.6)) < 0.0
    # steady temperature: Joule heat leaves as convection
    r0 = float(pack.r0_cell_ohm(0.6))
    t_ss = t0 + r0 * 20.0**2 / cfg.battery.cell_heat_transfer_coeff_w_per_k
    assert float(pack.temperature_rate_k_per_s(t_ss, -20.0, 0.6)) == pytest.approx(0, abs=1e-15)


def test_exergy_balance_closes(pack):
    soc = np.linspace(0.1, 1.0, 10)[:, None, None]
    i = np.linspace(-145.5, 145.5, 21)[None, :, None]
    t = np.linspace(260.0, 330.0, 8)[None, None, :]
    x = pack.exergy(soc, i, t)
    assert all(v.shape == (10, 21, 8) for v in x.values())
    residual = x["x_chem_w"] + x["x_work_w"] + x["x_dest_w"] + x["x_heat_w"] - x["x_stored_w"]
    assert np.max(np.abs(residual)) < 1e-9 * np.max(np.abs(x["x_chem_w"]))
    assert np.all(x["x_dest_w"] <= 0.0)
    assert np.all(x["x_dest_w"][:, 10, :] == 0.0)  # no current, no destruction


def test_exergy_balance_at_steady_temperature(pack, cfg):
    soc = np.linspace(0.4, 0.8, 5)[:, None]
    i = np.linspace(-140.0, 140.0, 8)[None, :]
    i_cell = i / 5
    h = cfg.battery.cell_heat_transfer_coeff_w_per_k
    t_ss = pack.t0_k + pack.r0_cell_ohm(soc) * i_cell**2 / h
    x = pack.exergy(soc, i, t_ss)
    np.testing.assert_allclose(x["x_stored_w"], 0.0, atol=1e-9)
    residual = x["x_chem_w"] + x["x_work_w"] + x["x_dest_w"] + x["x_heat_w"]
    assert np.max(np.abs(residual)) < 1e-8
    assert np.all(x["x_heat_w"] <= 0.0)


@settings(max_examples=40, deadline=None)
@given(soc=st.floats(0.0, 1.0), frac=st.floats(-1.0, 1.0), t=st.floats(250.0, 340.0))
def test_single_points_balance(pack, soc, frac, t):
    p_min, p_max = pack.power_limits_w(soc)
    p = -frac * p_min if frac < 0 else frac * p_max
    i, ok = pack.current_a(soc, p)
    assert ok
    x = pack.exergy(soc, i, t)
    total = sum(x[k] for k in ("x_chem_w", "x_work_w", "x_dest_w", "x_heat_w")) - x["x_stored_w"]
    assert abs(float(total)) < 1e-9 * (abs(float(x["x_chem_w"])) + 1.0)


@pytest.mark.parametrize(
    ("call", "name"),
    [
        (lambda b: b.ocv_pack_v(np.nan), "soc"),
        (lambda b: b.ocv_pack_v(1.2), "soc"),
        (lambda b: b.r0_cell_ohm(-0.1), "soc"),
        (lambda b: b.ocv_cell_v(0.5, -3.0), "temp_k"),
        (lambda b: b.current_a(0.5, np.nan), "p_batt_w"),
        (lambda b: b.step(0.5, 1e3, dt_s=0.0), "dt_s"),
        (lambda b: b.exergy(0.5, 10.0, -1.0), "t_batt_k"),
        (lambda b: b.exergy(0.5, np.inf, 300.0), "i_batt_a"),
        (lambda b: b.temperature_rate_k_per_s(-1.0, 1.0, 0.5), "t_cell_k"),
        (lambda b: b.temperature_rate_k_per_s(300.0, np.nan, 0.5), "i_cell_a"),
    ],
)
def test_bad_inputs_name_the_argument(pack, call, name):
    with pytest.raises(ValueError, match=name):
        call(pack)
