"""Longitudinal vehicle dynamics, backward-facing (paper §2.2).

The traction power demanded at the wheels is

    P_w = v (M dv/dt + M g sin(theta) + C_r M g cos(theta) + 1/2 rho_a A C_x v^2),

the paper's equation with F_brake = 0: the mechanical brakes are not an input here, they
take afterwards whatever braking power the traction motors cannot absorb (see
:mod:`exms_gym.demand`). P_w is positive in traction and negative when the vehicle must
be slowed down. The road grade is given as rise over run, theta = arctan(grade).

Parameter | Unit | Default | Source
--- | --- | --- | ---
``mass_kg`` (M) | kg | 13,430 | Paper Table 2
``gravity_m_per_s2`` (g) | m/s^2 | 9.81 | Paper Table 2
``air_density_kg_per_m3`` (rho_a) | kg/m^3 | 1.2 | Paper Table 2
``wheel_radius_m`` (R_w) | m | 0.59 | Paper Table 2 (ref. [44])
``rolling_resistance_coeff`` (C_r) | - | 0.01 | Paper Table 2 (ref. [44])
``drag_coeff`` (C_x) | - | 0.7 | Paper Table 2 (ref. [44])
``frontal_area_m2`` (A) | m^2 | 5.72 | Paper Table 2 (ref. [44])
``gearbox_efficiency`` (eta_GB) | - | 1 | Paper Table 2 (used by the motors, Eq. 3)
``top_speed_kmh`` | km/h | 105 | docs/modelling.md §2 (M-ATV, about 65 mph)
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from exms_gym.checks import finite as _finite
from exms_gym.config import VehicleBodyConfig

FloatArray = NDArray[np.float64]


class VehicleDynamics:
    """Road-load model of the vehicle body: force and power at the wheels.

    Args:
        cfg: the ``vehicle`` section of the vehicle configuration.

    All methods broadcast over numpy arrays. Speeds must be finite and non-negative
    (the missions drive forwards); accelerations and grades must be finite.
    """

    def __init__(self, cfg: VehicleBodyConfig) -> None:
        self.cfg = cfg

    @property
    def top_speed_mps(self) -> float:
        return self.cfg.top_speed_kmh / 3.6

    def resistance_force_n(self, speed_mps: ArrayLike, grade: ArrayLike) -> FloatArray:
        """Grade, rolling and aerodynamic resistance (N): the force at zero acceleration."""
        v = _finite("speed_mps", speed_mps)
        if np.any(v < 0.0):
            raise ValueError(f"speed_mps must be >= 0, got {v.min()}")
        theta = np.arctan(_finite("grade", grade))
        c = self.cfg
        weight = c.mass_kg * c.gravity_m_per_s2
        aero = 0.5 * c.air_density_kg_per_m3 * c.frontal_area_m2 * c.drag_coeff * v**2
        return weight * np.sin(theta) + c.rolling_resistance_coeff * weight * np.cos(theta) + aero

    def wheel_force_n(
        self, speed_mps: ArrayLike, accel_mps2: ArrayLike, grade: ArrayLike
    ) -> FloatArray:
        """Tractive force (N) the wheels must deliver to follow the speed profile."""
        a = _finite("accel_mps2", accel_mps2)
        return self.cfg.mass_kg * a + self.resistance_force_n(speed_mps, grade)

    def wheel_power_w(
        self, speed_mps: ArrayLike, accel_mps2: ArrayLike, grade: ArrayLike
    ) -> FloatArray:
        """Traction power (W) at the wheels, P_w of paper §2.2; negative when braking."""
        v = np.asarray(speed_mps, dtype=np.float64)
        return v * self.wheel_force_n(v, accel_mps2, grade)

    def wheel_speed_rad_s(self, speed_mps: ArrayLike) -> FloatArray:
        """Rotational speed of the wheels (rad/s), rolling without slip."""
        v = _finite("speed_mps", speed_mps)
        return v / self.cfg.wheel_radius_m
