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


def test_current_at_a_hand_calculated_point(pack, cfg):
    # SOC 0.5: stoichiometries x = 0.0279 + 0.5 (0.9014 - 0.0279) = 0.46465 and
    # y = 0.9084 + 0.5 (0.2661 - 0.9084) = 0.58725; Chen et al.'s fits give U_p = 3.841107 V,
    # U_n = 0.133344 V, OCV_cell 3.707763 V, OCV_pack 124 x = 459.7626 V; R0_cell(0.5) =
    # 0.024 Ohm (table), R0_pack = 124/5 x 0.024 = 0.5952 Ohm. At 20 kW Eq. (5) gives
    # I = (459.7626 - sqrt(459.7626^2 - 4 x 0.5952 x 20e3))/(2 x 0.5952) = 46.2726 A, and
    # with Q_batt = 5 x 4.85 Ah = 87,300 C, dSOC/dt = -5.30041e-4 per s.
    assert float(pack.ocv_cell_v(0.5)) == pytest.approx(3.707763, abs=1e-6)
    assert float(pack.ocv_pack_v(0.5)) == pytest.approx(459.7626, abs=1e-4)
    assert float(pack.r0_pack_ohm(0.5)) == pytest.approx(0.5952, rel=1e-12)
    i, ok = pack.current_a(0.5, 20e3)
    assert bool(ok) and float(i) == pytest.approx(46.2726, abs=1e-4)
    assert pack.capacity_c == pytest.approx(87300.0, rel=1e-12)
    assert float(pack.soc_rate_per_s(i)) == pytest.approx(-5.30041e-4, rel=1e-5)
    step = pack.step(0.5, 20e3, dt_s=10.0)
    assert float(step.soc_next) == pytest.approx(0.5 - 5.30041e-3, rel=1e-6)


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


def _body_exergy_j(cfg, t_k):
    """Thermal exergy of the pack's lumped mass at T: C_pack ((T - T0) - T0 ln(T/T0))."""
    t0 = cfg.reference.t0_k
    c = cfg.battery.n_series * cfg.battery.n_parallel * cfg.battery.cell_thermal_capacity_j_per_k
    return c * ((t_k - t0) - t0 * np.log(t_k / t0))


def _independent_terms(pack, cfg, soc, p, t):
    """Eq. (7)'s terms from the pack's charge flow and a lumped-body entropy balance.

    Chemical exergy released: the charge leaving per second, -dSOC/dt Q_batt, times the
    OCV (the Gibbs energy per charge). Work: the terminal power asked for. Heat
    N h (T0 - T) crosses at the cell temperature T: Carnot factor (1 - T0/T). Entropy
    balance of the body, C dT/dt / T = Q/T + S_gen, and X_dest = -T0 S_gen. Stored: the
    rate of change of C((T - T0) - T0 ln(T/T0)), a central difference along dT/dt.
    """
    b, t0 = cfg.battery, cfg.reference.t0_k
    n = b.n_series * b.n_parallel
    i, ok = pack.current_a(soc, p)
    assert np.all(ok)
    chem = -pack.soc_rate_per_s(i) * b.capacity_c * pack.ocv_pack_v(soc)
    q = n * b.cell_heat_transfer_coeff_w_per_k * (t0 - t)
    rate = pack.temperature_rate_k_per_s(t, i / b.n_parallel, soc)
    c = n * b.cell_thermal_capacity_j_per_k
    s_gen = c * rate / t - q / t
    dt = 1e-3 / np.maximum(np.abs(rate), 1e-3)
    stored = (_body_exergy_j(cfg, t + rate * dt) - _body_exergy_j(cfg, t - rate * dt)) / (2 * dt)
    terms = {
        "x_chem_w": chem,
        "x_work_w": -np.broadcast_to(p, np.shape(chem)),
        "x_heat_w": (1.0 - t0 / t) * q,
        "x_dest_w": -t0 * s_gen,
        "x_stored_w": stored,
    }
    return i, terms, c * rate - q  # the last: heat the body generates (first law: Joule)


def test_exergy_terms_match_the_charge_flow_and_an_entropy_balance(pack, cfg, grid):
    soc, p = grid
    t = np.linspace(260.0, 330.0, 8)[:, None, None]
    i, want, generated = _independent_terms(pack, cfg, soc[None], p[None], t)
    x = pack.exergy(soc[None], i, t)
    assert all(v.shape == (8, 20, 41) for v in x.values())
    scale = np.max(np.abs(want["x_chem_w"]))
    for key, ref in want.items():
        ref = np.broadcast_to(ref, x[key].shape)
        np.testing.assert_allclose(x[key], ref, rtol=1e-9, atol=1e-9 * scale, err_msg=key)
    # the body heats by what the circuit loses: chemical power released minus the output
    joule = np.broadcast_to(want["x_chem_w"] - p[None], generated.shape)
    np.testing.assert_allclose(generated, joule, rtol=1e-9, atol=1e-6)
    residual = sum(want[k] for k in ("x_chem_w", "x_work_w", "x_heat_w", "x_dest_w"))
    residual = residual - want["x_stored_w"]
    assert np.max(np.abs(residual)) < 1e-6 * scale
    assert np.all(x["x_dest_w"] <= 0.0)
    assert np.all(x["x_dest_w"][:, :, 20] == 0.0)  # no current, no destruction


def test_exergy_at_steady_temperature_by_hand(pack, cfg):
    # 20 kW at SOC 0.5: 46.2726 A, 9.254522 A a cell; with R0_cell 24 mOhm, Joule heat
    # 0.024 x 85.64619 = 2.055508 W a cell, steady at T0 + 2.055508/0.2085 = 308.0086 K;
    # the 620 cells then shed 1274.415 W, of which (1 - 298.15/308.0086) x 1274.415 =
    # 40.791 W is exergy, and destroy (298.15/308.0086) x 1274.415 = 1233.625 W
    i, _ = pack.current_a(0.5, 20e3)
    t_ss = 298.15 + 0.024 * (float(i) / 5) ** 2 / 0.2085
    assert t_ss == pytest.approx(308.0086, abs=1e-4)
    x = pack.exergy(0.5, i, t_ss)
    assert float(x["x_stored_w"]) == pytest.approx(0.0, abs=1e-9)
    assert float(x["x_heat_w"]) == pytest.approx(-40.791, abs=1e-3)
    assert float(x["x_dest_w"]) == pytest.approx(-1233.625, abs=1e-3)
    assert float(x["x_work_w"]) == pytest.approx(-20e3, rel=1e-12)


@settings(max_examples=40, deadline=None)
@given(soc=st.floats(0.0, 1.0), frac=st.floats(-1.0, 1.0), t=st.floats(250.0, 340.0))
def test_single_points_match_the_independent_terms(pack, cfg, soc, frac, t):
    p_min, p_max = pack.power_limits_w(soc)
    p = -frac * p_min if frac < 0 else frac * p_max
    i, want, _ = _independent_terms(pack, cfg, soc, p, t)
    x = pack.exergy(soc, i, t)
    scale = abs(float(want["x_chem_w"])) + 1.0
    for key, ref in want.items():
        assert float(x[key]) == pytest.approx(float(ref), rel=1e-9, abs=1e-9 * scale), key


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
