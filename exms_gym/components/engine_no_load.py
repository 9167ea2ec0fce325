"""The engine's no-load state against published heavy-duty engine maps.

docs/modelling.md §6.11. The engine's idle fuel is its Willans line's intercept (lifted to a
published map's under the light-load reading, §6.12), raised by the first-law cycle as far
as the cycle needs to deliver the friction work (§6.5, §6.11). This module sets it beside
the no-load fuel of published heavy-duty diesel maps (:mod:`.published_no_load`, which names
their sources), scaled to the engine's displacement at equal mean effective pressure, and
asks what the published fuel would make of the idle exhaust through the engine's own
first-law cycle. A map's motoring torque is not used: with it as the friction, the 12.7 L
engine's no-load point would be 57 % efficient indicated, which no diesel is at idle."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from exms_gym.components import engine_first_law as flc
from exms_gym.components.engine import RPM_TO_RAD_S
from exms_gym.components.published_no_load import PUBLISHED

__all__ = [
    "NoLoadExhaust",
    "comparison",
    "exhaust_with_fuel",
    "fuel_mep_pa",
]

FloatArray = NDArray[np.float64]


def fuel_mep_pa(p_fuel_w: float, speed_rpm: float, displacement_m3: float) -> float:
    """Fuel power as a mean effective pressure of a four-stroke engine (Pa)."""
    return p_fuel_w / (displacement_m3 * speed_rpm / 120.0)


def comparison(engine, published=PUBLISHED):  # -> pandas.DataFrame
    """The engine's no-load fuel beside each published map's, at the map's speeds within
    the engine's range: one row per (map, speed), fuel MEPs in kPa and their ratio."""
    import pandas as pd

    c = engine.cfg
    rows = []
    for ref in published:
        rpm = np.array([s for s in ref.speed_rpm if c.speed_min_rpm <= s <= c.speed_max_rpm])
        model = engine.evaluate(rpm * RPM_TO_RAD_S, np.zeros_like(rpm)).p_fuel_w
        for s, p_fuel in zip(rpm, model, strict=True):
            own = fuel_mep_pa(float(p_fuel), s, engine.displacement_m3) / 1e3
            theirs = fuel_mep_pa(ref.fuel_power_w(s), s, ref.displacement_m3) / 1e3
            rows.append({"map": ref.name, "speed_rpm": float(s), "published_fuel_mep_kpa": theirs,
                         "model_fuel_mep_kpa": own, "model_over_published": own / theirs})  # fmt: skip
    return pd.DataFrame(rows)


@dataclass(frozen=True)
class NoLoadExhaust:
    """The engine's first-law cycle at no load with a given fuel, phased to deliver the
    friction work: the start of its burn, its wall heat, and the exhaust it leaves."""

    p_fuel_w: float
    start_deg: float
    q_wall_w: float
    h_exh_w: float  # enthalpy rise over the intake, referred to T0 (the engine's h_exh)
    t_exh_k: float


def exhaust_with_fuel(engine, speed_rad_s: float, p_fuel_w: float) -> NoLoadExhaust:
    """Phase the first-law cycle of ``engine`` (its burn duration and Woschni scale) so
    that ``p_fuel_w`` at no load delivers the friction work, on the retarded side of the
    best start; the exhaust by the first law. ValueError if that fuel cannot deliver it,
    or if the engine has no first-law cycle."""
    burn = engine.cfg.burn_duration_deg
    if burn is None:
        raise ValueError("the engine runs the Seiliger trace: it has no first-law cycle")
    target = float(engine.friction_power_w(speed_rad_s))

    def work(start_deg: FloatArray):
        n = start_deg.size
        return flc.run_cycle(engine, np.full(n, speed_rad_s), np.full(n, p_fuel_w), start_deg,
                             burn)  # fmt: skip

    # a cycle costs about the same for one start as for many: scan, scan the bracket
    # finely, interpolate, and run the start found
    starts = np.arange(-30.0, 61.0, 2.5)
    scan = work(starts).w_ind_w
    top = int(np.argmax(scan))
    if scan[-1] >= target:
        raise ValueError("the burn cannot be retarded enough within the starts searched")
    if scan[top] >= target:
        hi = top + int(np.argmax(scan[top:] < target))
        fine = np.linspace(starts[hi - 1], starts[hi], 101)
        excess = work(fine).w_ind_w - target
    else:  # the best start may lie between two scanned: look there finely
        fine = np.linspace(starts[max(top - 1, 0)], starts[top + 1], 101)
        excess = work(fine).w_ind_w - target
        best = int(np.argmax(excess))
        if excess[best] < 0.0:
            raise ValueError(f"{p_fuel_w / 1e3:.2f} kW of fuel cannot deliver the friction "
                             f"work ({target / 1e3:.2f} kW) at any start of the burn")  # fmt: skip
        fine, excess = fine[best:], excess[best:]
    k = max(int(np.argmax(excess < 0.0)), 1)
    start = fine[k - 1] + excess[k - 1] / (excess[k - 1] - excess[k]) * (fine[k] - fine[k - 1])
    run = work(np.array([start]))
    q_wall = float(run.q_wall_w[0])
    h_exh = p_fuel_w - float(run.w_ind_w[0]) - q_wall
    t_exh = float(engine.exhaust_temperature_k(speed_rad_s, p_fuel_w, h_exh))
    return NoLoadExhaust(p_fuel_w, float(start), q_wall, h_exh, t_exh)
