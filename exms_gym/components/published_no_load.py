"""Published no-load fuel of heavy-duty diesels, and the light-load fuel it sets.

docs/modelling.md §6.11, §6.12. The reference maps (numbers carried over, no code). VECTO,
the European Commission's Vehicle Energy Consumption calculation TOol (TU Graz; European
Union Public Licence 1.2), generic declaration-mode engines, their fuel maps at zero torque:

- ``Generic Vehicles/Declaration Mode/Group2_RigidTruck_4x2/175kW.vmap``: the "175kW 6.8l
  Engine" (``Engine_175kW_6.8l.veng``: 6,871 cm^3, idle 600 rpm);
- ``Generic Vehicles/Declaration Mode/Group5_Tractor_4x2/325kW.vmap``: the "325kW 12.7l
  Engine" (``Engine_325kW_12.7l.veng``: 12,740 cm^3, idle 600 rpm).

Their rows are g/h of VECTO's reference diesel, whose net calorific value is 42,700 kJ/kg
(``VectoCore/VectoCore/Resources/Declaration/FuelTypes.csv``). The maps are an engine's on
a test bed: VECTO adds the vehicle's auxiliaries (fan, steering pump, compressor,
alternator) separately. Both maps repeat their 500 rpm row at 600 rpm; those rows are kept
as published.

The light-load reading (``engine.light_load_fuel``, ``engine.light_load_fade``; §6.12) lifts
the engine's Willans line at low torque to a published map's no-load fuel, scaled to the
engine's displacement at equal mean effective pressure, and lets the lift fade with the
load tau/tau_fl:

    P_fuel,base = P_Willans + max(P_pub(omega) - P_Willans(omega, 0), 0) (1 - load/fade)^2

for load < fade, P_Willans beyond it. The quadratic fade meets the line with its slope. A
fade so short that the lift falls faster than the line rises (2 excess/fade above the line's
slope omega tau_fl/e) would make the fuel fall with torque near no load; it is refused.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "BY_KEY",
    "PUBLISHED",
    "VECTO_12_7L",
    "VECTO_6_9L",
    "VECTO_DIESEL_NCV_J_PER_KG",
    "LightLoadLift",
    "PublishedNoLoad",
    "light_load_rise_w",
]

FloatArray = NDArray[np.float64]

VECTO_DIESEL_NCV_J_PER_KG = 42.7e6
"""VECTO's reference diesel ("Diesel CI"), ``NCV_stdVecto`` of ``FuelTypes.csv``."""


@dataclass(frozen=True)
class PublishedNoLoad:
    """A published engine map's no-load fuel (zero torque) against speed."""

    name: str
    source: str
    displacement_m3: float
    speed_rpm: tuple[float, ...]
    fuel_g_h: tuple[float, ...]

    def fuel_power_w(self, speed_rpm: ArrayLike) -> FloatArray:
        """The map's no-load fuel power at ``speed_rpm`` (linear between its speeds);
        ValueError outside them."""
        rpm = np.asarray(speed_rpm, dtype=np.float64)
        lo, hi = self.speed_rpm[0], self.speed_rpm[-1]
        if not np.all((rpm >= lo) & (rpm <= hi)):
            bad = rpm[~((rpm >= lo) & (rpm <= hi))] if rpm.ndim else rpm
            raise ValueError(
                f"{self.name} is published at {lo:g}-{hi:g} rpm, not {np.ravel(bad)[0]:g}"
            )
        g_h = np.interp(rpm, self.speed_rpm, self.fuel_g_h)
        return g_h / 3.6e6 * VECTO_DIESEL_NCV_J_PER_KG

    def scaled_fuel_power_w(self, speed_rpm: ArrayLike, displacement_m3: float) -> FloatArray:
        """The no-load fuel of an engine of ``displacement_m3`` at the map's mean effective
        pressure: the fuel power scaled by the displacement."""
        return self.fuel_power_w(speed_rpm) * displacement_m3 / self.displacement_m3


VECTO_6_9L = PublishedNoLoad(
    name="VECTO 175kW 6.8l",
    source="VECTO, Generic Vehicles/Declaration Mode/Group2_RigidTruck_4x2/175kW.vmap",
    displacement_m3=6.871e-3,
    speed_rpm=(600.0, 808.5, 1017.0, 1225.4, 1433.9, 1661.8, 1834.7, 2007.5, 2180.3, 2353.2),
    fuel_g_h=(
        508.0,
        737.35,
        966.7,
        1216.133,
        1607.511,
        2026.982,
        2385.627,
        2806.425,
        3323.097,
        3807.896,
    ),  # fmt: skip
)
VECTO_12_7L = PublishedNoLoad(
    name="VECTO 325kW 12.7l",
    source="VECTO, Generic Vehicles/Declaration Mode/Group5_Tractor_4x2/325kW.vmap",
    displacement_m3=12.74e-3,
    speed_rpm=(600.0, 750.9, 901.8, 1052.7, 1203.6, 1367.1, 1489.6, 1612.2, 1734.7, 1857.3),
    fuel_g_h=(
        1355.0,
        1649.255,
        2210.735,
        2768.035,
        3086.704,
        3845.344,
        4373.424,
        4904.015,
        5586.953,
        6673.839,
    ),  # fmt: skip
)
PUBLISHED = (VECTO_6_9L, VECTO_12_7L)
"""The published maps, in the order the no-load comparison lists them."""
BY_KEY = {"vecto_6_9l": VECTO_6_9L, "vecto_12_7l": VECTO_12_7L}
"""The maps under the names ``engine.light_load_fuel`` takes."""


def light_load_rise_w(
    published_w: ArrayLike, willans_no_load_w: ArrayLike, load: ArrayLike, fade: float
) -> FloatArray:
    """The lift of the Willans line at ``load`` (tau/tau_fl): the published no-load fuel's
    excess over the line's intercept (none where the line lies above it), fading
    quadratically to nothing at ``load = fade``."""
    if not 0.0 < fade < 1.0:
        raise ValueError(f"the fade must lie in (0, 1), got {fade}")
    excess = np.maximum(np.asarray(published_w, float) - np.asarray(willans_no_load_w, float), 0.0)
    left = np.clip(1.0 - np.asarray(load, dtype=np.float64) / fade, 0.0, 1.0)
    return excess * left**2


class LightLoadLift:
    """The light-load reading of an engine: its lift of the Willans line (:func:`light_load_rise_w`)
    towards the published map's no-load fuel, scaled to the engine's displacement.

    Raises:
        ValueError: a fade so short that the fuel would fall with torque near no load
            (the message names ``engine.light_load_fade`` and the least fade).
    """

    def __init__(self, engine, published: PublishedNoLoad, fade: float):
        self.engine, self.published, self.fade = engine, published, float(fade)
        w = np.linspace(engine.speed_min_rad_s, engine.speed_max_rad_s, 261)
        excess = self.published_w(w) - engine.willans_fuel_power_w(w, 0.0)
        slope = w * engine.full_load_torque_nm(w) / engine.willans_efficiency(w)  # per load
        least = 2.0 * np.maximum(excess, 0.0) / slope
        if self.fade < least.max():
            rpm = float(w[np.argmax(least)]) * 30.0 / np.pi
            raise ValueError(
                f"engine.light_load_fade {self.fade:g}: the lift would fade faster than the "
                f"Willans line rises, so the fuel would fall with torque near no load at "
                f"{rpm:.0f} rpm; the least fade is {least.max():.4f}"
            )

    def published_w(self, speed_rad_s: ArrayLike) -> FloatArray:
        """The published no-load fuel at the engine's displacement, W (speed in rad/s)."""
        e = self.engine
        w = np.clip(np.asarray(speed_rad_s, float), e.speed_min_rad_s, e.speed_max_rad_s)
        return self.published.scaled_fuel_power_w(w * 30.0 / np.pi, e.displacement_m3)

    def rise_w(self, speed_rad_s: ArrayLike, torque_nm: ArrayLike) -> FloatArray:
        """The lift at (speed, torque), W (speed held to the engine's range)."""
        e = self.engine
        w = np.clip(np.asarray(speed_rad_s, float), e.speed_min_rad_s, e.speed_max_rad_s)
        load = np.asarray(torque_nm, float) / np.maximum(e.full_load_torque_nm(w), 1e-9)
        return light_load_rise_w(self.published_w(w), e.willans_fuel_power_w(w, 0.0), load,
                                 self.fade)  # fmt: skip
