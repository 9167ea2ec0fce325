"""The objectives of the paper's three strategies, their running-cost columns and units.

Home of the objective names: every module that takes an objective checks it here.

Objective | minimizes | running cost | unit (rate, integral, report)
--- | --- | --- | ---
``fuel`` | fuel, EMS (Eq. 14) | ṁ_f | kg/s, kg, kg
``exergy_destruction`` | genset exergy destruction, ExMS 1 (Eq. 15) | abs(Ẋ_dest,genset) | W, J, MJ
``heat_exergy`` | genset heat exergy, ExMS 2 (Eq. 16) | abs(Ẋ_heat,genset) | W, J, MJ
"""

from __future__ import annotations

from types import MappingProxyType

__all__ = ["COST_COLUMN", "COST_UNIT", "OBJECTIVES", "check_objective", "report_unit"]

OBJECTIVES: tuple[str, ...] = ("fuel", "exergy_destruction", "heat_exergy")

#: the column along an operating line that is each objective's running cost (SI, per second)
COST_COLUMN = MappingProxyType(
    {"fuel": "fuel_kg_s", "exergy_destruction": "x_dest_genset_w", "heat_exergy": "x_heat_genset_w"}
)
#: unit of each objective's running cost and of its integral (SI)
COST_UNIT = MappingProxyType(
    {"fuel": ("kg/s", "kg"), "exergy_destruction": ("W", "J"), "heat_exergy": ("W", "J")}
)
_REPORT = MappingProxyType(
    {"fuel": ("kg", 1.0), "exergy_destruction": ("MJ", 1e-6), "heat_exergy": ("MJ", 1e-6)}
)


def check_objective(objective: str) -> str:
    """``objective`` itself if it names one of :data:`OBJECTIVES`.

    Raises:
        ValueError: naming the unknown objective and the known ones.
    """
    if objective not in OBJECTIVES:
        expected = ", ".join(OBJECTIVES)
        raise ValueError(f"unknown objective {objective!r}; expected one of {expected}")
    return objective


def report_unit(objective: str) -> tuple[str, float]:
    """Reporting unit of an objective's integral and the factor from SI (kg; J to MJ)."""
    return _REPORT[check_objective(objective)]
