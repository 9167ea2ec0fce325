"""The objectives: the paper's three strategies and any non-negative weighting of them.

Home of the objective names: every module that takes an objective checks it here.

Objective | minimizes | running cost | unit (rate, integral, report)
--- | --- | --- | ---
``fuel`` | fuel, EMS (Eq. 14) | ṁ_f | kg/s, kg, kg
``exergy_destruction`` | genset exergy destruction, ExMS 1 (Eq. 15) | abs(Ẋ_dest,genset) | W, J, MJ
``heat_exergy`` | genset heat exergy, ExMS 2 (Eq. 16) | abs(Ẋ_heat,genset) | W, J, MJ
weighted, e.g. ``fuel=1,heat_exergy=0.5`` | Σ w_i c_i / c_i,ref | dimensionless | 1, s, s

A weighted objective combines the three running costs c_i with non-negative weights w_i,
each made dimensionless by its reference rate c_i,ref: its value on the fuel (EMS)
operating line at the reference point (:data:`REFERENCE_POINT`, P_gen = 100 kW at
T_gen = T0), so that one second of the genset at that point costs about Σ w_i. Its
integral is in reference seconds. It has its own operating line (for each P_gen and node
temperature the engine speed of least weighted cost, :mod:`exms_gym.maps`), cost tables
and polynomial fit. A weighting with a single positive weight *is* that named objective,
whatever the weight's value: the same line, the same costs in their own unit, the same
results. Objectives are written as names (:func:`objective_name`): a named objective by
its name, a weighting as ``term=weight`` pairs joined by commas in the order of
:data:`OBJECTIVES` (``fuel=1,heat_exergy=0.5``); :func:`check_objective` turns a name, a
pair string or a mapping into that canonical name.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from types import MappingProxyType
from typing import NamedTuple

__all__ = [
    "COST_COLUMN",
    "COST_UNIT",
    "OBJECTIVES",
    "REFERENCE_POINT",
    "WEIGHTED_COST_COLUMN",
    "check_objective",
    "cost_column",
    "cost_unit",
    "is_named",
    "objective_name",
    "objective_weights",
    "report_unit",
]

OBJECTIVES: tuple[str, ...] = ("fuel", "exergy_destruction", "heat_exergy")

#: the column along an operating line that is each objective's running cost (SI, per second)
COST_COLUMN = MappingProxyType(
    {"fuel": "fuel_kg_s", "exergy_destruction": "x_dest_genset_w", "heat_exergy": "x_heat_genset_w"}
)
#: the column of a weighted objective's (dimensionless) running cost along its line
WEIGHTED_COST_COLUMN = "weighted_cost"
#: unit of each objective's running cost and of its integral (SI)
COST_UNIT = MappingProxyType(
    {"fuel": ("kg/s", "kg"), "exergy_destruction": ("W", "J"), "heat_exergy": ("W", "J")}
)
_REPORT = MappingProxyType(
    {"fuel": ("kg", 1.0), "exergy_destruction": ("MJ", 1e-6), "heat_exergy": ("MJ", 1e-6)}
)


class ReferencePoint(NamedTuple):
    """Where the reference rates of a weighted objective are read."""

    p_gen_w: float  # generator power
    node: int  # index of the node temperature (0: T0)
    line: str  # the operating line


#: the reference rates are each term's running cost at 100 kW and T0 on the fuel line
REFERENCE_POINT = ReferencePoint(p_gen_w=100e3, node=0, line="fuel")


def objective_weights(objective: str | Mapping[str, float]) -> dict[str, float]:
    """The positive weights of an objective (``{"fuel": 1.0}`` for ``"fuel"``).

    Raises:
        ValueError: naming the unknown term, the bad weight or the malformed pair.
    """
    if isinstance(objective, Mapping):
        pairs = list(objective.items())
    elif isinstance(objective, str):
        text = objective.strip()
        if text in OBJECTIVES:
            return {text: 1.0}
        if "=" not in text:
            expected = ", ".join(OBJECTIVES)
            raise ValueError(
                f"unknown objective {objective!r}; expected one of {expected} or weights "
                "such as 'fuel=1,heat_exergy=0.5'"
            )
        pairs = []
        for part in text.split(","):
            term, sep, value = part.partition("=")
            if not sep:
                raise ValueError(f"objective {objective!r}: {part!r} is not term=weight")
            try:
                pairs.append((term.strip(), float(value)))
            except ValueError:
                raise ValueError(
                    f"objective {objective!r}: weight {value.strip()!r} of {term.strip()!r} "
                    "is not a number"
                ) from None
    else:
        raise ValueError(f"an objective is a name or a mapping of weights, got {objective!r}")
    weights: dict[str, float] = {}
    for term, w in pairs:
        if term not in OBJECTIVES:
            raise ValueError(
                f"objective {objective!r}: unknown term {term!r}; expected {', '.join(OBJECTIVES)}"
            )
        if term in weights:
            raise ValueError(f"objective {objective!r}: {term!r} given twice")
        if isinstance(w, bool) or not isinstance(w, int | float) or not math.isfinite(w) or w < 0:
            raise ValueError(
                f"objective {objective!r}: the weight of {term!r} must be a finite number "
                f">= 0, got {w!r}"
            )
        if w > 0:
            weights[term] = float(w)
    if not weights:
        raise ValueError(f"objective {objective!r}: at least one weight must be positive")
    return {t: weights[t] for t in OBJECTIVES if t in weights}


def objective_name(objective: str | Mapping[str, float]) -> str:
    """The canonical name: the term's name for one positive weight, else ``a=w,b=w``."""
    w = objective_weights(objective)
    if len(w) == 1:
        return next(iter(w))
    return ",".join(f"{t}={v:g}" for t, v in w.items())


def check_objective(objective: str | Mapping[str, float]) -> str:
    """The canonical name of ``objective`` (a name, a ``term=weight`` string or a mapping).

    Raises:
        ValueError: naming what is wrong.
    """
    return objective_name(objective)


def is_named(objective: str) -> bool:
    """Whether ``objective`` is one of the paper's three (not a weighting)."""
    return check_objective(objective) in OBJECTIVES


def cost_column(objective: str) -> str:
    """The column along the objective's operating line that is its running cost."""
    name = check_objective(objective)
    return COST_COLUMN[name] if name in OBJECTIVES else WEIGHTED_COST_COLUMN


def cost_unit(objective: str) -> tuple[str, str]:
    """Unit of the objective's running cost and of its integral."""
    name = check_objective(objective)
    return COST_UNIT[name] if name in OBJECTIVES else ("1", "s")


def report_unit(objective: str) -> tuple[str, float]:
    """Reporting unit of an objective's integral and the factor from SI (kg; J to MJ;
    reference seconds for a weighting)."""
    name = check_objective(objective)
    return _REPORT[name] if name in OBJECTIVES else ("ref-s", 1.0)
