"""Genset: the engine and the generator on one shaft, and the §2.7 balance of the pair."""

from __future__ import annotations

import gas_balances as gb
import numpy as np
import pytest

from exms_gym.components.engine import DieselEngine
from exms_gym.components.generator import InductionGenerator
from exms_gym.components.genset import Genset
from exms_gym.config import load_vehicle_config

CFG = load_vehicle_config()
GENSET = Genset(CFG)
GAS = gb.Environment.from_config(CFG)
RPM = np.pi / 30.0
SPEED = np.linspace(900.0, 2100.0, 7)[:, None, None] * RPM
P_GEN = np.linspace(0.0, 250e3, 11)[None, :, None]
T_GEN = np.array([25.0, 80.0, 130.0])[None, None, :] + 273.15


@pytest.fixture(scope="module")
def point():
    return GENSET.at_electrical_power(SPEED, P_GEN, T_GEN)


def _generator_entropy_generation(pt, temp):
    """S_gen of the generator from the entropy balance of its lumped body, W/K.

    C dT/dt / T = Q/T + S_gen, and the body's first law C dT/dt = Q + (P_mech - P_elec):
    S_gen = (P_mech - P_elec)/T, what the shaft gives and the terminals do not take, at
    the winding temperature (not the sum of the circuit's loss terms).
    """
    return (pt.p_mech_w - pt.p_elec_w) / temp


def test_engine_and_generator_share_the_shaft(point):
    """P_eng = P_mech,gen = P_gen + P_loss,gen at one speed: the engine covers the losses."""
    ep, gp = point.engine, point.generator
    f = point.feasible
    assert f.mean() > 0.7 and (~f).any()
    shape = f.shape
    np.testing.assert_allclose(ep.speed_rpm * RPM, np.broadcast_to(SPEED, shape), rtol=1e-12)
    np.testing.assert_allclose(ep.torque_nm, gp.torque_nm, rtol=1e-12)
    np.testing.assert_allclose(ep.p_eng_w[f], gp.p_mech_w[f], rtol=1e-12)
    np.testing.assert_allclose(point.p_gen_w[f], np.broadcast_to(P_GEN, shape)[f], atol=1e-6)
    loss = gp.p_scl_w + gp.p_rcl_w + gp.p_iron_w + gp.p_fric_w
    np.testing.assert_allclose(ep.p_eng_w[f], point.p_gen_w[f] + loss[f], rtol=1e-9)
    assert np.all(ep.p_eng_w[f] > point.p_gen_w[f])


def test_the_parts_are_the_components_on_their_own(point):
    engine = DieselEngine(CFG.engine, CFG.reference)
    gen = InductionGenerator(CFG.generator, CFG.reference)
    gp = gen.at_electrical_power(SPEED, P_GEN, T_GEN)
    ep = engine.evaluate(np.broadcast_to(SPEED, gp.p_mech_w.shape), gp.p_mech_w / SPEED)
    for name in ("p_fuel_w", "x_heat_w", "x_dest_w", "t_exh_k"):
        np.testing.assert_allclose(getattr(point.engine, name), getattr(ep, name), rtol=1e-9)
    np.testing.assert_allclose(point.fuel_kg_s, ep.p_fuel_w / CFG.engine.lhv_j_per_kg, rtol=1e-12)
    assert (point.feasible == (gp.feasible & ep.feasible & (gp.p_elec_w <= 268e3))).all()


def test_genset_destruction_is_t0_times_the_entropy_generated_in_both(point):
    """|X_dest,genset| = T0 (S_gen,eng + S_gen,gen), each from its own entropy balance."""
    f = point.feasible
    ep, gp = point.engine, point.generator
    s_eng = gb.entropy_generation_w_per_k(GAS, gb.streams(GAS, GENSET.engine, ep), ep)
    s_gen = _generator_entropy_generation(gp, np.broadcast_to(T_GEN, f.shape))
    want = GAS.t0_k * (s_eng.reshape(f.shape) + s_gen)
    np.testing.assert_allclose(point.x_dest_genset_w[f], want[f], rtol=1e-9)
    # the generator's share is what it loses, discounted to T0/T: 1-5 % of the total here
    share = GAS.t0_k * s_gen[f] / want[f]
    assert share.min() > 0.005 and share.max() < 0.2


def test_genset_exergy_balance_from_independent_terms(point):
    """§2.7 with every term derived again: fuel by Eq. (12), the streams from gas states,
    the heats at their temperatures, the destruction T0 S_gen, the generator's stored
    exergy (1 - T0/T) C dT/dt; the sum is zero, and so is the model's own residual."""
    f = point.feasible
    ep, gp = point.engine, point.generator
    t0 = GAS.t0_k
    temp = np.broadcast_to(T_GEN, f.shape)
    s = gb.streams(GAS, GENSET.engine, ep)
    x_fuel = 1.0615963 * ep.p_fuel_w
    x_in = GAS.flow_exergy_w(s.n_air, s.t_air, s.x_air).reshape(f.shape)
    x_exh = -GAS.flow_exergy_w(s.n_exh, s.t_exh, s.x_exh).reshape(f.shape)
    x_heat_eng = -(1.0 - t0 / ep.t_cyl_k) * ep.q_cyl_w
    h = CFG.generator.heat_transfer_coeff_w_per_k
    q_gen = h * (t0 - temp)
    x_heat_gen = (1.0 - t0 / temp) * q_gen
    stored = (1.0 - t0 / temp) * (q_gen + gp.p_mech_w - gp.p_elec_w)
    s_total = gb.entropy_generation_w_per_k(GAS, s, ep).reshape(f.shape)
    s_total = s_total + _generator_entropy_generation(gp, temp)
    total = x_fuel + x_in + x_exh + x_heat_eng + x_heat_gen - point.p_gen_w - t0 * s_total
    scale = np.max(x_fuel)
    assert np.max(np.abs(total - stored)[f]) < 1e-5 * scale  # phi to its printed digits
    assert np.max(np.abs(point.balance_residual_w[f])) < 1e-9 * scale
    np.testing.assert_allclose(point.gen_exergy["x_stored_w"][f], stored[f], rtol=1e-9, atol=1e-6)


def test_heat_exergy_cost_is_the_larger_magnitude_of_the_two_eq16(point):
    f = point.feasible
    eng = np.abs(point.engine.x_heat_w)
    gen = np.abs(point.gen_exergy["x_heat_w"])
    np.testing.assert_allclose(point.x_heat_genset_w[f], np.maximum(eng, gen)[f], rtol=1e-12)
    # the engine's heat exergy dominates everywhere (min |X_heat,eng| 1.7 kW, at idle;
    # the generator's at most 1.49 kW, at 130 °C)
    assert np.all(eng[f] > gen[f])


def test_shaft_torque_and_electrical_power_routes_agree(point):
    f = point.feasible
    back = GENSET.at_shaft_torque(SPEED, point.engine.torque_nm, T_GEN)
    assert np.all(back.feasible[f])
    np.testing.assert_allclose(back.p_gen_w[f], point.p_gen_w[f], rtol=1e-8, atol=1e-3)
    np.testing.assert_allclose(back.fuel_kg_s[f], point.fuel_kg_s[f], rtol=1e-9)
    np.testing.assert_allclose(back.x_dest_genset_w[f], point.x_dest_genset_w[f], rtol=1e-8)


def test_ratings_bound_the_feasible_set():
    w = 2100 * RPM
    # at 2,100 rpm 240 kW takes 257.1 kW of shaft power; 245 kW would need more than the
    # engine's 260 kW (its point is then the full-load placeholder)
    pt = GENSET.at_electrical_power(w, np.array([200e3, 240e3, 245e3]), 298.15)
    assert pt.feasible.tolist() == [True, True, False]
    assert float(pt.engine.p_eng_w[1]) < CFG.engine.rated_power_w
    assert not bool(pt.engine.feasible[2]) and bool(pt.generator.feasible[2])
    low = GENSET.at_electrical_power(900 * RPM, np.array([50e3, 150e3]), 298.15)
    assert low.feasible.tolist() == [True, False]  # beyond the full-load torque at 900 rpm
    assert not bool(low.engine.feasible[1])
