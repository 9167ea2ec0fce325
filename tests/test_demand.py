"""Demand chain (Eqs. 1-4): wheels -> motors -> bus, checked by balances and limits."""

from __future__ import annotations

import numpy as np
import pytest

from exms_gym.components.motor import TractionMotor
from exms_gym.config import VehicleBodyConfig, load_vehicle_config
from exms_gym.demand import compute_demand, summarize, wheel_steps
from exms_gym.missions import Mission, MissionInfeasibleError, load_mission

CFG = load_vehicle_config()
MOT = TractionMotor(CFG.motor, CFG.vehicle, CFG.reference)

# A fixed reference vehicle (a mid-size car), independent of the M-ATV configuration.
CAR = VehicleBodyConfig(
    mass_kg=1500.0,
    gravity_m_per_s2=9.81,
    air_density_kg_per_m3=1.2,
    wheel_radius_m=0.3,
    rolling_resistance_coeff=0.009,
    drag_coeff=0.3,
    frontal_area_m2=2.2,
    gearbox_efficiency=1.0,
    top_speed_kmh=200.0,
)


def _net_wheel_energy_by_hand(m: Mission, body: VehicleBodyConfig) -> float:
    """Net work at the wheels, term by term: kinetic + potential + rolling + aero (J).

    With the step's mean speed and acceleration dv/dt, v_mean * dv = d(v^2/2): the
    inertial work telescopes to the change of kinetic energy.
    """
    v = m.speed_mps
    v_mean = 0.5 * (v[1:] + v[:-1])
    ds = v_mean * m.dt_s
    cos_t = 1.0 / np.sqrt(1.0 + (0.5 * (m.grade[1:] + m.grade[:-1])) ** 2)
    weight = body.mass_kg * body.gravity_m_per_s2
    kinetic = 0.5 * body.mass_kg * (v[-1] ** 2 - v[0] ** 2)
    potential = weight * m.elevation_m
    rolling = body.rolling_resistance_coeff * weight * np.sum(cos_t * ds)
    k_aero = 0.5 * body.air_density_kg_per_m3 * body.frontal_area_m2 * body.drag_coeff
    aero = k_aero * np.sum(v_mean**3) * m.dt_s
    return kinetic + potential + rolling + aero


@pytest.mark.parametrize("name", ["udds", "hwfet", "longhaul"])
def test_wheel_energy_of_a_standard_cycle_matches_the_hand_calculation(name: str) -> None:
    m = load_mission(name)
    _, _, _, p_wheel = wheel_steps(m, CAR)
    e_model = float(np.sum(p_wheel) * m.dt_s)
    assert e_model == pytest.approx(_net_wheel_energy_by_hand(m, CAR), rel=1e-3)


def test_udds_wheel_energy_for_the_reference_car_is_in_the_known_range() -> None:
    # a mid-size car needs roughly 0.08-0.12 kWh/km of positive traction work on the UDDS
    m = load_mission("udds")
    _, _, _, p_wheel = wheel_steps(m, CAR)
    kwh_per_km = np.sum(np.maximum(p_wheel, 0.0)) / 3.6e6 / (m.distance_m / 1e3)
    assert 0.06 < kwh_per_km < 0.14


@pytest.fixture(scope="module")
def slope():
    return compute_demand(load_mission("munson-slope"), CFG)


def test_shapes_and_bus_balance_eq1(slope) -> None:
    d = slope
    n = d.mission.n_steps
    for arr in (d.t_s, d.p_wheel_w, d.p_req_w, d.t_mot_k, d.motor_torque_nm, d.x_dest_mot_w):
        assert arr.shape == (n,) and np.all(np.isfinite(arr))
    assert np.array_equal(d.p_req_w, CFG.motor.count * d.p_mot_elec_w + d.p_aux_w)
    assert np.allclose(d.p_mot_elec_w, d.p_mot_mech_w + d.p_mot_loss_w)


def test_motor_points_stay_in_the_envelope(slope) -> None:
    tmax = MOT.max_torque_nm(slope.motor_speed_rad_s)
    assert np.all(np.abs(slope.motor_torque_nm) <= tmax * (1 + 1e-9))
    assert np.all(slope.motor_speed_rad_s <= MOT.max_speed_rad_s)


def test_wheel_power_balance_with_a_lossy_gearbox() -> None:
    body = CFG.vehicle.model_copy(update={"gearbox_efficiency": 0.9})
    cfg = CFG.model_copy(update={"vehicle": body})
    m = load_mission("udds")
    d = compute_demand(m, cfg)
    n, eta = CFG.motor.count, 0.9
    trac = d.p_wheel_w >= 0
    assert np.allclose(d.p_wheel_w[trac], n * eta * d.p_mot_mech_w[trac])
    brk = ~trac
    assert np.allclose(d.p_wheel_w[brk], n * d.p_mot_mech_w[brk] / eta - d.p_brake_w[brk])
    assert np.all(d.p_brake_w >= 0.0)


def _mission(speed: np.ndarray, grade: float = 0.0, name: str = "test") -> Mission:
    n = len(speed)
    return Mission(
        name=name,
        description="test",
        provenance="test",
        time_s=np.arange(n, dtype=float),
        speed_mps=speed,
        grade=np.full(n, grade),
        aux_power_w=np.zeros(n),
    )


def test_hard_braking_is_shared_with_the_mechanical_brakes() -> None:
    v = np.concatenate([np.full(5, 20.0), 20.0 - 4.0 * np.arange(1, 6)])
    d = compute_demand(_mission(v), CFG)
    hard = d.accel_mps2 < -1.0
    assert np.all(d.p_brake_w[hard] > 0.0)
    tmax = MOT.max_torque_nm(d.motor_speed_rad_s[hard])
    assert np.allclose(d.motor_torque_nm[hard], -tmax)
    assert np.all(d.p_brake_w[~hard] == 0.0)


def test_standstill_draws_nothing_from_the_motors() -> None:
    d = compute_demand(_mission(np.zeros(10), grade=0.1), CFG)
    assert np.all(d.p_mot_elec_w == 0.0) and np.all(d.motor_torque_nm == 0.0)


def test_traction_beyond_the_motors_is_infeasible() -> None:
    v = np.concatenate([np.full(3, 10.0), [10.0 + 5.0, 20.0]])
    with pytest.raises(MissionInfeasibleError, match=r"step 2 \(t = 2 s\).*at most .* kW"):
        compute_demand(_mission(v), CFG)


def test_speed_beyond_the_motor_top_speed_is_infeasible() -> None:
    with pytest.raises(MissionInfeasibleError, match=r"step 2 \(t = 2 s\).*106.2 km/h.*top speed"):
        compute_demand(_mission(np.array([27.0, 28.0, 29.0, 30.0, 31.0])), CFG)


def test_motor_temperature_follows_explicit_euler_from_t0(slope) -> None:
    t = slope.t_mot_k
    assert t[0] == CFG.reference.t0_k
    rate = MOT.temperature_rate_k_per_s(t[:-1], slope.p_mot_loss_w[:-1])
    assert np.allclose(t[1:], t[:-1] + rate * slope.dt_s, rtol=0, atol=1e-9)
    assert np.all(t[1:] > CFG.reference.t0_k)


def test_motor_exergy_terms(slope) -> None:
    n, t0 = CFG.motor.count, CFG.reference.t0_k
    assert np.allclose(slope.x_dest_mot_w, -n * t0 * slope.p_mot_loss_w / slope.t_mot_k)
    assert np.all(slope.x_dest_mot_w < 0.0) and np.all(slope.x_heat_mot_w <= 0.0)


def test_munson_wheel_power_is_plausible_for_the_truck() -> None:
    flat = summarize(load_mission("munson"), CFG)
    slope = summarize(load_mission("munson-slope"), CFG)
    assert 10.0 < flat["mean_p_wheel_kw"] < 40.0
    assert flat["infeasible"] is None and slope["infeasible"] is None
    four_motors_kw = CFG.motor.count * CFG.motor.rated_power_w / 1e3
    assert 50.0 < slope["peak_p_wheel_kw"] < 0.5 * four_motors_kw


def test_aux_load_adds_to_the_bus_demand_only() -> None:
    a = compute_demand(load_mission("munson-slope"), CFG)
    b = compute_demand(load_mission("munson-slope-aux40"), CFG)
    assert np.array_equal(a.p_wheel_w, b.p_wheel_w)
    assert np.allclose(b.p_req_w - a.p_req_w, 40e3)


def test_infeasible_standard_cycles_are_reported_not_crashed() -> None:
    s = summarize(load_mission("us06"), CFG)
    assert "top speed" in s["infeasible"] and s["energy_wheel_traction_mj"] > 0.0
