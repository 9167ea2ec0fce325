"""Electrical power demand of a mission: wheels -> hub motors -> DC bus (Eqs. 1-4).

For each 1 s step k, from t_k to t_k+1, the vehicle runs at the mean speed
(v_k + v_k+1)/2 with the acceleration (v_k+1 - v_k)/dt on the mean grade; the work at
the wheels over the step is then exact for the kinetic energy, since
mean(v) * dv = d(v^2 / 2). From the wheel power P_w (§2.2):

1. motor shaft power, Eq. (3): P_mot,m = P_w / (n eta_GB) in traction,
   P_w eta_GB / n when braking, with n = ``motor.count``;
2. traction beyond the motors' power at that speed, or a speed beyond their top speed,
   raises :class:`MissionInfeasibleError`: the backward model cannot follow the mission;
3. regenerative braking is limited by the same torque envelope; the mechanical brakes
   take the rest, P_brake = -P_w - n |P_mot,m| / eta_GB (>= 0);
4. motor electrical power from the loss model, Eq. (2) (:class:`TractionMotor`), and the
   bus demand, Eq. (1): P_req = n P_mot,e + P_aux (converters ideal);
5. motor temperature, Eq. (4), from T0 by explicit Euler at 1 s; the exergy terms of
   step k are taken at the temperature at t_k.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.signal import lfilter

from exms_gym.components.motor import RPM_TO_RAD_S, TractionMotor
from exms_gym.components.vehicle import VehicleDynamics
from exms_gym.config import VehicleBodyConfig, VehicleConfig
from exms_gym.missions.mission import FloatArray, Mission, MissionInfeasibleError

__all__ = [
    "STAT_LABELS",
    "Demand",
    "MissionInfeasibleError",
    "compute_demand",
    "summarize",
    "wheel_steps",
]

_TOL = 1e-9


@dataclass(frozen=True, eq=False)
class Demand:
    """Per-step demand of a mission (arrays of length N, step k from t_k to t_k+1).

    Powers are in W, per motor where the name says ``mot`` and not ``motors``:
    ``p_mot_mech_w`` and ``p_mot_elec_w`` are one motor's; ``x_dest_mot_w`` and
    ``x_heat_mot_w`` are all motors together (<= 0, paper signs).
    """

    t_s: FloatArray
    speed_mps: FloatArray
    grade: FloatArray
    accel_mps2: FloatArray
    p_wheel_w: FloatArray
    p_brake_w: FloatArray
    motor_speed_rad_s: FloatArray
    motor_torque_nm: FloatArray
    p_mot_mech_w: FloatArray
    p_mot_elec_w: FloatArray
    p_mot_loss_w: FloatArray
    p_aux_w: FloatArray
    p_req_w: FloatArray
    t_mot_k: FloatArray
    x_dest_mot_w: FloatArray
    x_heat_mot_w: FloatArray
    mission: Mission
    motor_count: int
    dt_s: float = 1.0

    @property
    def n_steps(self) -> int:
        return self.t_s.shape[0]


def wheel_steps(
    mission: Mission, body: VehicleBodyConfig
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Mean speed, acceleration, mean grade and wheel power (W) of each step."""
    v, g, dt = mission.speed_mps, mission.grade, mission.dt_s
    v_mean = 0.5 * (v[1:] + v[:-1])
    accel = np.diff(v) / dt
    g_mean = 0.5 * (g[1:] + g[:-1])
    p_wheel = VehicleDynamics(body).wheel_power_w(v_mean, accel, g_mean)
    return v_mean, accel, g_mean, p_wheel


def compute_demand(mission: Mission, cfg: VehicleConfig) -> Demand:
    """Wheel power, motor operating points and bus demand P_req(t) of a mission.

    Raises:
        MissionInfeasibleError: at the first step where the motors cannot deliver the
            traction asked, or must spin beyond their top speed.
    """
    body, n = cfg.vehicle, cfg.motor.count
    eta_gb = body.gearbox_efficiency
    motor = TractionMotor(cfg.motor, body, cfg.reference)
    v_mean, accel, g_mean, p_wheel = wheel_steps(mission, body)
    t_s = mission.time_s[:-1]

    omega = motor.motor_speed_rad_s(v_mean)
    too_fast = omega > motor.max_speed_rad_s * (1.0 + _TOL)
    if np.any(too_fast):
        k = int(np.argmax(too_fast))
        raise MissionInfeasibleError(
            f"mission {mission.name!r}: step {k} (t = {t_s[k]:g} s): the speed "
            f"{v_mean[k] * 3.6:.1f} km/h asks {omega[k] / RPM_TO_RAD_S:.0f} rpm of the motors, "
            f"above their top speed of {cfg.motor.max_speed_rpm:.0f} rpm "
            f"({body.top_speed_kmh:g} km/h)"
        )

    p_asked = np.where(p_wheel >= 0.0, p_wheel / (n * eta_gb), p_wheel * eta_gb / n)
    p_max = motor.max_power_w(omega)
    short = p_asked > p_max * (1.0 + _TOL)
    if np.any(short):
        k = int(np.argmax(short))
        raise MissionInfeasibleError(
            f"mission {mission.name!r}: step {k} (t = {t_s[k]:g} s): the wheels ask "
            f"{p_wheel[k] / 1e3:.1f} kW at {v_mean[k] * 3.6:.1f} km/h, "
            f"{accel[k]:.2f} m/s^2, grade {100 * g_mean[k]:.1f} %; the {n} motors deliver "
            f"at most {n * p_max[k] * eta_gb / 1e3:.1f} kW at that speed"
        )
    regen_limited = p_asked < -p_max
    p_mech = np.where(regen_limited, -p_max, p_asked)
    p_brake = np.where(regen_limited, -p_wheel - n * p_max / eta_gb, 0.0)
    moving = omega > 0.0
    torque = np.where(moving, p_mech / np.where(moving, omega, 1.0), 0.0)
    point = motor.operate(omega, torque)

    # Explicit Euler, theta = T - T0: theta_k+1 = (1 - h dt / C) theta_k + dt P_loss,k / C
    c, h, dt = cfg.motor.thermal_capacity_j_per_k, cfg.motor.heat_transfer_coeff_w_per_k, 1.0
    theta = lfilter([0.0, dt / c], [1.0, -(1.0 - h * dt / c)], point.p_loss_w)
    t_mot = cfg.reference.t0_k + theta
    x = motor.exergy(t_mot, point.p_loss_w)

    aux = 0.5 * (mission.aux_power_w[1:] + mission.aux_power_w[:-1])
    return Demand(
        t_s=t_s,
        speed_mps=v_mean,
        grade=g_mean,
        accel_mps2=accel,
        p_wheel_w=p_wheel,
        p_brake_w=p_brake,
        motor_speed_rad_s=omega,
        motor_torque_nm=torque,
        p_mot_mech_w=point.p_mech_w,
        p_mot_elec_w=point.p_elec_w,
        p_mot_loss_w=point.p_loss_w,
        p_aux_w=aux,
        p_req_w=n * point.p_elec_w + aux,
        t_mot_k=t_mot,
        x_dest_mot_w=n * x["x_dest_w"],
        x_heat_mot_w=n * x["x_heat_w"],
        mission=mission,
        motor_count=n,
        dt_s=mission.dt_s,
    )


#: what each figure of :func:`summarize` is, in words (its unit is its key's ending)
STAT_LABELS = {
    "duration_s": "duration",
    "distance_km": "distance",
    "elevation_m": "net elevation",
    "mean_speed_kmh": "mean speed",
    "mean_p_wheel_kw": "mean wheel power",
    "mean_traction_p_wheel_kw": "mean wheel power in traction",
    "peak_p_wheel_kw": "peak wheel power",
    "min_p_wheel_kw": "least wheel power",
    "energy_wheel_traction_mj": "energy at the wheels (traction)",
    "energy_wheel_braking_mj": "braking energy at the wheels",
    "energy_regen_mj": "regenerated energy (electrical)",
    "energy_mech_brake_mj": "mechanical brakes",
    "energy_motor_loss_mj": "motor losses",
    "energy_aux_mj": "auxiliary energy",
    "energy_req_mj": "electrical demand P_req: energy",
    "mean_p_req_kw": "P_req, mean",
    "peak_p_req_kw": "P_req, peak",
    "min_p_req_kw": "P_req, least",
    "t_mot_max_c": "motor temperature, max",
    "x_dest_mot_mj": "motors' exergy destruction |X_dest,mot|",
    "x_heat_mot_mj": "motors' heat exergy X_heat,mot",
}


def summarize(mission: Mission, cfg: VehicleConfig) -> dict[str, Any]:
    """Figures of a mission for reports (edge units: km, kW, MJ, C).

    The wheel figures need only the vehicle body; the electrical ones need a feasible
    mission: for an infeasible one ``infeasible`` holds the reason and they are absent.
    """
    v_mean, _, _, p_wheel = wheel_steps(mission, cfg.vehicle)
    dt = mission.dt_s
    out: dict[str, Any] = {
        "name": mission.name,
        "duration_s": mission.duration_s,
        "distance_km": mission.distance_m / 1e3,
        "elevation_m": mission.elevation_m,
        "mean_speed_kmh": float(np.mean(v_mean)) * 3.6,
        "mean_p_wheel_kw": float(np.mean(p_wheel)) / 1e3,
        "mean_traction_p_wheel_kw": float(np.mean(np.maximum(p_wheel, 0.0))) / 1e3,
        "peak_p_wheel_kw": float(np.max(p_wheel)) / 1e3,
        "min_p_wheel_kw": float(np.min(p_wheel)) / 1e3,
        "energy_wheel_traction_mj": float(np.sum(np.maximum(p_wheel, 0.0)) * dt) / 1e6,
        "energy_wheel_braking_mj": float(-np.sum(np.minimum(p_wheel, 0.0)) * dt) / 1e6,
        "infeasible": None,
    }
    try:
        d = compute_demand(mission, cfg)
    except MissionInfeasibleError as err:
        out["infeasible"] = str(err)
        return out
    p_motors = d.motor_count * d.p_mot_elec_w
    out.update(
        {
            "energy_regen_mj": float(-np.sum(np.minimum(p_motors, 0.0)) * dt) / 1e6,
            "energy_mech_brake_mj": float(np.sum(d.p_brake_w) * dt) / 1e6,
            "energy_motor_loss_mj": float(np.sum(d.motor_count * d.p_mot_loss_w) * dt) / 1e6,
            "energy_aux_mj": float(np.sum(d.p_aux_w) * dt) / 1e6,
            "energy_req_mj": float(np.sum(d.p_req_w) * dt) / 1e6,
            "mean_p_req_kw": float(np.mean(d.p_req_w)) / 1e3,
            "peak_p_req_kw": float(np.max(d.p_req_w)) / 1e3,
            "min_p_req_kw": float(np.min(d.p_req_w)) / 1e3,
            "t_mot_max_c": float(np.max(d.t_mot_k)) - 273.15,
            "x_dest_mot_mj": float(np.sum(d.x_dest_mot_w) * dt) / 1e6,
            "x_heat_mot_mj": float(np.sum(d.x_heat_mot_w) * dt) / 1e6,
        }
    )
    return out
