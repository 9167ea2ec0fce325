"""The engine's cylinder as a single-zone first-law cycle
(:mod:`exms_gym.components.engine_first_law`): its integration checked by Cantera, its
first law against the engine's residual, what it says of the Willans idle fuel, and the
``first_law`` reading, the default engine (docs/modelling.md §6.11), against the Seiliger
trace of the profile m_atv-seiliger (§6.8), which is ``ENGINE`` here."""

from __future__ import annotations

from typing import NamedTuple

import gas_balances as gb
import numpy as np
import pytest

from exms_gym.components import engine_first_law as flc
from exms_gym.components.engine import RPM_TO_RAD_S, DieselEngine
from exms_gym.components.thermo import SPECIES
from exms_gym.config import load_vehicle_config
from exms_gym.profiles import load_vehicle

#: the Seiliger trace's engine: the Willans fuel, the air path and the cycle's geometry
CFG = load_vehicle("m_atv-seiliger").cfg
ENGINE = DieselEngine(CFG.engine, CFG.reference)
IDLE_W = 800.0 * RPM_TO_RAD_S
RATED_W = 2100.0 * RPM_TO_RAD_S
#: the Woschni scale at which the rated point, phased to deliver its Willans work, loses
#: the §6.10 share of its fuel power to the walls (measured: 17.1 % at 2.2, 19.7 % at 2.4)
RATED_SHARE_SCALE = 2.3
#: DOE VTO Fact #861: 0.44 US gal/h at no-load idle for 6-10 L diesel trucks, as fuel power
#: (diesel at 840 kg/m^3, the configured LHV)
DOE_IDLE_FUEL_W = 0.44 * 3.785411784e-3 * 840.0 / 3600.0 * CFG.engine.lhv_j_per_kg
STARTS_DEG = np.arange(-30.0, 12.5, 2.5)
BURNS_DEG = np.array([20.0, 40.0, 60.0])
AIR = gb.Environment.from_config(CFG).x0


def _cantera(t, p, n):
    """The one Cantera phase of tests/gas_balances.py set to moles ``n`` at (t, p)."""
    gas = gb._gas()
    x = np.zeros(gas.n_species)
    for k, name in enumerate(SPECIES):
        x[gas.species_index(name)] = n[k]
    gas.TPX = t, p, x
    return gas


def _otto_work_j(t_ivc, p_ivc, n_ivc, n_end, h_fuel_j):
    """Per cycle: isentropic compression to V_c, constant-volume burn, isentropic expansion
    to V_max, by Cantera states (adiabatic, instantaneous combustion at TDC)."""
    r_c = CFG.engine.compression_ratio
    gas = _cantera(t_ivc, p_ivc, n_ivc)
    m0 = n_ivc.sum() * gas.mean_molecular_weight / 1000.0
    u_ivc = gas.int_energy_mass * m0
    gas.SV = gas.entropy_mass, gas.volume_mass / r_c
    v_tdc = gas.volume_mass * m0  # m^3
    u_burn = gas.int_energy_mass * m0 + h_fuel_j
    products = _cantera(1000.0, 1e5, n_end)
    m1 = n_end.sum() * products.mean_molecular_weight / 1000.0
    products.UV = u_burn / m1, v_tdc / m1
    products.SV = products.entropy_mass, products.volume_mass * r_c
    return u_ivc + h_fuel_j - products.int_energy_mass * m1


def test_an_adiabatic_near_instant_burn_delivers_the_fuel_air_otto_cycle_work():
    """With no wall heat and a 1° burn at TDC, the crank integration's work is that of the
    ideal constant-volume fuel-air cycle between the same end states."""
    w = np.array([IDLE_W, 1500.0 * RPM_TO_RAD_S, RATED_W])
    tau = np.array([0.0, 700.0, ENGINE.full_load_torque_nm(RATED_W)])
    p_fuel = ENGINE.fuel_power_w(w, tau)
    cyc = flc.run_cycle(ENGINE, w, p_fuel, -0.5, 1.0, woschni_scale=0.0, n_crank=1440)
    n_fuel = (cyc.n_end - cyc.n_ivc)[:, 2] / ENGINE.fuel.x  # CO2 formed per fuel mole
    for i in range(w.size):
        expected = _otto_work_j(cyc.t_ivc_k[i], cyc.p_ivc_pa[i], cyc.n_ivc[i], cyc.n_end[i],
                                n_fuel[i] * ENGINE.fuel.enthalpy_t0_j_per_mol)  # fmt: skip
        got = cyc.w_ind_w[i] / cyc.per_s[i]
        assert got == pytest.approx(expected, rel=1e-3), i
    # an Otto cycle's efficiency with a lean charge at r_c = 17: between 50 % and 1 - 17^-0.4
    eff = cyc.w_ind_w / p_fuel
    assert np.all((eff > 0.5) & (eff < 1.0 - 17.0**-0.4))


def test_a_longer_burn_and_the_wall_heat_each_cost_work():
    w = np.full(3, 1500.0 * RPM_TO_RAD_S)
    p_fuel = ENGINE.fuel_power_w(w, 700.0)
    burns = np.array([10.0, 40.0, 80.0])
    adiabatic = flc.run_cycle(ENGINE, w, p_fuel, -burns / 2.0, burns, woschni_scale=0.0)
    assert np.all(np.diff(adiabatic.w_ind_w) < 0.0)  # nearer constant volume, more work
    assert np.allclose(adiabatic.q_wall_w, 0.0)
    cooled = flc.run_cycle(ENGINE, w, p_fuel, -burns / 2.0, burns)
    assert np.all(cooled.q_wall_w > 0.0)
    assert np.all(cooled.w_ind_w < adiabatic.w_ind_w)
    assert np.all(cooled.t_peak_k < adiabatic.t_peak_k)


def _phased_to(w, p_fuel, target_w, burn_deg, scale):
    """The cycle at the retarded start that delivers ``target_w`` (linear between starts)."""
    starts = np.arange(-25.0, 61.0, 1.0)
    cyc = flc.run_cycle(ENGINE, np.full(starts.size, w), np.full(starts.size, p_fuel), starts,
                  burn_deg, woschni_scale=scale)  # fmt: skip
    ratio = cyc.w_ind_w / target_w
    top = int(np.argmax(ratio))
    assert ratio[top] > 1.0 > ratio[-1], "the target lies beyond the starts searched"
    k = top + int(np.argmax(ratio[top:] < 1.0))
    a = (ratio[k - 1] - 1.0) / (ratio[k - 1] - ratio[k])
    start = starts[k - 1] + a
    return flc.run_cycle(ENGINE, np.array([w]), np.array([p_fuel]), start, burn_deg,
                   woschni_scale=scale)  # fmt: skip


class _Exhaust(NamedTuple):
    rise_w: float  # enthalpy rise over the intake: the engine's h_exh
    t_k: float  # the exhaust's mixed-mean temperature


def _exhaust(cyc, w: float, p_fuel_w: float) -> _Exhaust:
    """The exhaust of a one-point cycle, by Cantera states: its end state blown down and
    displaced at the exchange pressure p_e, less the residual left in the clearance volume;
    the fresh charge's enthalpy taken off, and both referred to T0 as the engine's h_exh."""
    p_e, n_end, per_s = cyc.p_ivc_pa[0], cyc.n_end[0], cyc.per_s[0]
    u_end = _cantera(cyc.t_end_k[0], cyc.p_end_pa[0], n_end).int_energy_mole / 1e3 * n_end.sum()
    u_res = _cantera(cyc.t_blowdown_k[0], p_e, n_end).int_energy_mole / 1e3 * cyc.n_residual[0]
    v_d1 = ENGINE.displacement_m3 / CFG.engine.n_cylinders
    h_out = u_end - u_res + p_e * v_d1  # J per cycle, carried by n_end - n_residual moles
    gas = _cantera(800.0, p_e, n_end)
    gas.HP = h_out / (n_end.sum() - cyc.n_residual[0]) * 1e3 / gas.mean_molecular_weight, p_e
    t_exh = float(gas.T)  # read now: the states below reuse the one Cantera phase
    _, t_im, n_air = ENGINE.air_path(w, p_fuel_w)
    h_fresh = gb.enthalpy_molar(t_im, AIR)[0] * float(n_air) / per_s
    n_fuel = p_fuel_w / CFG.engine.lhv_j_per_kg / ENGINE.fuel.molar_mass_kg_per_mol
    # over T0, the products' and the intake's enthalpies differ by n_f (h_f - LHV)
    fuel = ENGINE.fuel
    rise = (h_out - h_fresh) * per_s - n_fuel * (fuel.enthalpy_t0_j_per_mol - fuel.lhv_j_per_mol)
    return _Exhaust(float(rise), t_exh)


def test_the_exhaust_from_the_cycles_end_state_is_the_first_law_residual():
    """Phased to deliver the Willans work, the cycle's exhaust from its end state is the
    engine's first-law residual with the cycle's wall heat: fuel - work - friction - wall."""
    tau = float(ENGINE.full_load_torque_nm(RATED_W))
    p = ENGINE.evaluate(RATED_W, tau)
    p_fuel, target = float(p.p_fuel_w), float(p.p_eng_w + p.p_fric_w)
    cyc = _phased_to(RATED_W, p_fuel, target, 40.0, RATED_SHARE_SCALE)
    assert cyc.w_ind_w[0] == pytest.approx(target, rel=2e-3)
    exhaust = _exhaust(cyc, RATED_W, p_fuel)
    residual = p_fuel - cyc.w_ind_w[0] - cyc.q_wall_w[0]
    assert exhaust.rise_w == pytest.approx(residual, rel=0.0, abs=1e-3 * p_fuel)
    # the wall heat is the §6.10 share at rated power, the exhaust in its 650-900 K
    assert 0.17 < cyc.q_wall_w[0] / p_fuel < 0.20
    assert 650.0 < exhaust.t_k < 900.0


def test_the_willans_idle_fuel_cannot_drive_the_engines_friction_through_a_first_law_cycle():
    """docs/modelling.md §6.11: at the wall heat that the rated point's §6.10 share asks, no
    start or length of the burn lets the Willans line's idle fuel (8.2 kW) deliver the
    friction work it must (3.6 kW at 800 rpm, no load); the DOE's idle fuel can."""
    p_fric = float(ENGINE.friction_power_w(IDLE_W))
    willans = float(ENGINE.fuel_power_w(IDLE_W, 0.0))
    assert 8.0e3 < willans < 8.4e3 and 16.0e3 < DOE_IDLE_FUEL_W < 17.5e3
    fuels = np.array([willans, DOE_IDLE_FUEL_W])
    f, s, b = np.meshgrid(fuels, STARTS_DEG, BURNS_DEG, indexing="ij")
    cyc = flc.run_cycle(ENGINE, np.full(f.size, IDLE_W), f.ravel(), s.ravel(), b.ravel(),
                  woschni_scale=RATED_SHARE_SCALE)  # fmt: skip
    best = cyc.w_ind_w.reshape(f.shape).max(axis=(1, 2))
    assert best[0] < 0.75 * p_fric
    assert best[1] > p_fric


def test_with_the_doe_idle_fuel_the_first_law_cycle_leaves_a_hotter_idle_exhaust():
    """docs/modelling.md §6.11: phased to deliver the friction work, the DOE's idle fuel
    leaves the cylinder at 441 K (the trace: 327 K), near the 451 K that the 12.7 L
    published map's no-load fuel, about as much, leaves through the default engine."""
    p_fric = float(ENGINE.friction_power_w(IDLE_W))
    cyc = _phased_to(IDLE_W, DOE_IDLE_FUEL_W, p_fric, 20.0, RATED_SHARE_SCALE)
    exhaust = _exhaust(cyc, IDLE_W, DOE_IDLE_FUEL_W)
    residual = DOE_IDLE_FUEL_W - cyc.w_ind_w[0] - cyc.q_wall_w[0]
    assert exhaust.rise_w == pytest.approx(residual, rel=0.0, abs=1e-3 * DOE_IDLE_FUEL_W)
    assert exhaust.t_k == pytest.approx(441.0, abs=2.0)
    assert float(ENGINE.evaluate(IDLE_W, 0.0).t_exh_k) < 340.0  # the model's, §6.11


# ---- the reading: the default engine (m_atv) ------------------------------------------


@pytest.fixture(scope="module")
def first_law() -> DieselEngine:
    cfg = load_vehicle_config()
    assert cfg.engine.first_law and not CFG.engine.first_law
    return DieselEngine(cfg.engine, cfg.reference)


def test_the_first_law_engines_exhaust_is_its_cycles_at_the_phasing_nodes(first_law):
    """The non-tautological first law of the reading: at nodes of the phasing grid (one
    with the fuel raised), the engine's exhaust enthalpy (its residual) is the one the
    cycle's end state gives, by Cantera states; and the cycle delivers P_eng + P_fric."""
    fl = first_law.first_law
    last, half = fl.speed_rad_s.size - 1, int(np.searchsorted(fl.load, 0.5))
    raised = tuple(
        int(i) for i in np.unravel_index(np.argmax(fl.fuel_factor), fl.fuel_factor.shape)
    )
    # idle, mid-map, rated, 800 rpm full load, and the node of the most raised fuel
    nodes = [(0, 0), (10, half), (last, fl.load.size - 1), (0, fl.load.size - 1), raised]
    assert fl.fuel_factor[raised] > 1.01 and fl.fuel_factor[last, -1] == 1.0
    for i, j in nodes:
        w = float(fl.speed_rad_s[i])
        tau = float(fl.load[j] * first_law.full_load_torque_nm(w))
        p = first_law.evaluate(w, tau)
        start = fl.start_deg[i, j]
        cyc = flc.run_cycle(first_law, np.array([w]), np.array([float(p.p_fuel_w)]), start,
                            fl.burn_deg)  # fmt: skip
        target = float(p.p_eng_w + p.p_fric_w)
        assert cyc.w_ind_w[0] == pytest.approx(target, rel=1e-4), (i, j)
        assert cyc.q_wall_w[0] == pytest.approx(float(p.q_cyl_w), rel=1e-6), (i, j)
        exhaust = _exhaust(cyc, w, float(p.p_fuel_w))
        assert exhaust.rise_w == pytest.approx(float(p.h_exh_w), abs=1e-3 * float(p.p_fuel_w))
        assert exhaust.t_k == pytest.approx(float(p.t_exh_k), abs=5.0), (i, j)


def test_the_first_law_reading_changes_the_cylinder_and_the_fuel_it_cannot_deliver_only(
    first_law,
):
    """Brake work, friction and the envelope are the Seiliger engine's; the fuel is the
    Willans line's wherever the cycle delivers its work (from 1,250 rpm at a quarter load
    and more) and above it elsewhere; both balances close, X_others <= 0 over the map."""
    w = np.linspace(800.0, 2100.0, 53)[:, None] * RPM_TO_RAD_S
    tau = np.linspace(0.0, 1.0, 41)[None, :] * ENGINE.full_load_torque_nm(w)
    a, b = ENGINE.evaluate(w, tau), first_law.evaluate(w, tau)
    for name in ("p_eng_w", "p_fric_w", "x_work_w", "x_fric_w", "feasible"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert np.all(b.p_fuel_w >= a.p_fuel_w * (1.0 - 1e-12))
    reached = (w >= 1250.0 * RPM_TO_RAD_S) & (tau >= 0.25 * ENGINE.full_load_torque_nm(w))
    np.testing.assert_allclose(b.p_fuel_w[reached], a.p_fuel_w[reached], rtol=1e-12)
    assert np.max(b.p_fuel_w / a.p_fuel_w) > 1.2  # idle
    assert np.all(np.abs(b.energy_residual_w()) < 1e-6 * b.p_fuel_w)
    assert np.all(np.abs(b.exergy_residual_w()) < 1e-6 * b.x_fuel_w)
    assert np.all(b.x_others_w < 0.0)
    assert np.all(b.t_cyl_k < a.t_cyl_k)  # the gas that loses its heat is cooler
    assert np.all(np.isfinite(b.t_exh_k)) and np.all(b.t_exh_k > 350.0)


def test_a_first_law_cycle_without_a_burn_duration_is_refused():
    from exms_gym.config import ConfigError, with_overrides

    with pytest.raises((ConfigError, ValueError), match="burn_duration_deg"):
        with_overrides(CFG, {"engine.cycle_model": "first_law"}, file="test")


# ---- the default engine by the laws test_engine.py holds the trace to ------------------

LAW_RPM = np.linspace(800.0, 2100.0, 53)


@pytest.fixture(scope="module")
def law_map(first_law):
    """The default engine over 53 speeds x 41 loads (idle and full load included)."""
    w = LAW_RPM[:, None] * RPM_TO_RAD_S
    tau = np.linspace(0.0, 1.0, 41)[None, :] * first_law.full_load_torque_nm(w)
    return first_law.evaluate(w, tau)


def test_the_default_engines_balances_close_by_the_gas_states(first_law, law_map):
    """First law and Gouy-Stodola from Cantera states of what crosses the boundary, as
    tests/test_engine.py checks the trace: the fuel factor and the phased wall heat keep
    the engine's own books closed."""
    gas = gb.Environment.from_config(load_vehicle_config())
    s = gb.streams(gas, first_law, law_map)
    scale = float(np.max(law_map.p_fuel_w))
    assert np.max(np.abs(gb.first_law_residual_w(gas, s, law_map))) <= 1e-10 * scale
    s_gen = gb.entropy_generation_w_per_k(gas, s, law_map)
    assert np.all(s_gen > 0.0)
    err = gas.t0_k * s_gen + np.ravel(law_map.x_dest_w)
    assert np.max(np.abs(err)) <= 1e-10 * float(np.max(law_map.x_fuel_w))


def test_the_default_engines_destructions_and_outgoing_transfers_are_negative(law_map):
    assert law_map.feasible.all()
    for name in ("x_comb_w", "x_fric_w", "x_heat_w", "x_exh_w", "x_work_w"):
        assert np.all(getattr(law_map, name) <= 0.0), name
    # documented (§6.11): X_others <= -1.08 kW, a margin the trace (-0.145 kW) does not have
    assert np.max(law_map.x_others_w) == pytest.approx(-1.08e3, abs=10.0)
    assert np.all(law_map.t_cyl_k > load_vehicle_config().engine.wall_temp_k)
    assert np.all(law_map.t_exh_k > 350.0)


def test_the_default_engine_looks_like_a_heavy_duty_diesel(first_law):
    """Documented (§6.11, the k_W = 2.0 calibration; §6.12, the light-load lift): at rated
    power 15.2 % of the fuel to the walls and the exhaust at 887 K; at idle the published
    no-load fuel, 12.6 kW, and the exhaust at 397 K."""
    rated = first_law.evaluate(RATED_W, float(first_law.full_load_torque_nm(RATED_W)))
    assert float(rated.p_eng_w) == pytest.approx(260e3, rel=1e-3)
    assert float(rated.q_cyl_w / rated.p_fuel_w) == pytest.approx(0.152, abs=1e-3)
    assert float(rated.t_exh_k) == pytest.approx(887.0, abs=1.0)
    idle = first_law.evaluate(IDLE_W, 0.0)
    assert float(idle.p_fuel_w) == pytest.approx(12.6e3, abs=50.0)
    assert float(idle.t_exh_k) == pytest.approx(397.0, abs=1.0)
    assert float(idle.p_fuel_w) < DOE_IDLE_FUEL_W  # the DOE's figure is not reached


def test_the_default_engines_heat_leaves_hotter_at_low_speed_and_rises_with_torque(
    first_law, law_map
):
    """App. C and Figs. 7-9 with the first-law cycle: at constant power the gas where the
    heat leaves is cooler at higher speed, so the least heat exergy lies at higher speeds
    than the least fuel; along each speed fuel, wall heat and heat exergy rise with torque."""
    for name, sign in (("p_fuel_w", 1.0), ("q_cyl_w", 1.0), ("x_heat_w", -1.0)):
        step = sign * np.diff(getattr(law_map, name), axis=1)
        assert np.all(step > 0.0), name
    faster = 0
    powers = np.arange(20e3, 255e3, 10e3)
    w = LAW_RPM * RPM_TO_RAD_S
    for p in powers:
        line = first_law.evaluate(w, p / w)
        ok = line.feasible
        assert ok.sum() >= 2, p
        assert np.all(np.diff(line.t_cyl_k[ok]) < 0.0), p
        i_fuel = np.argmin(np.where(ok, line.p_fuel_w, np.inf))
        i_heat = np.argmin(np.where(ok, -line.x_heat_w, np.inf))
        faster += LAW_RPM[i_heat] > LAW_RPM[i_fuel]
    assert faster >= 0.8 * powers.size
