"""Why a point of the powertrain is infeasible: the constraint codes of Eq. (18).

Home of the reason codes. The compiled kernels (:mod:`exms_gym.kernels`) return them as
plain integers, the numpy API as int8 arrays, the DP names them in its diagnostics and
the environment in ``info["constraint"]``; all of them read this enum. The first binding
constraint wins, in the order below (battery side first, then the genset side).
"""

from __future__ import annotations

from enum import IntEnum
from types import MappingProxyType

__all__ = ["REASON_TEXT", "Reason", "reason_name"]


class Reason(IntEnum):
    """Why a point is infeasible (``OK``: feasible)."""

    OK = 0
    CELL_CURRENT = 1
    BATTERY_POWER = 2
    SOC_LOW = 3
    SOC_HIGH = 4
    P_GEN_LOW = 5
    P_GEN_HIGH = 6
    P_ENG_HIGH = 7
    T_GEN_HIGH = 8
    SOC_FINAL = 9  # the terminal SOC window (the DP's last stage)


REASON_TEXT = MappingProxyType(
    {
        Reason.OK: "feasible",
        Reason.CELL_CURRENT: "cell current outside [I_cell,min, I_cell,max]",
        Reason.BATTERY_POWER: "battery power beyond what the pack can deliver (Eq. 5 has no root)",
        Reason.SOC_LOW: "SOC below SOC_min",
        Reason.SOC_HIGH: "SOC above SOC_max",
        Reason.P_GEN_LOW: "generator power below P_gen,min",
        Reason.P_GEN_HIGH: "generator power above P_gen,max",
        Reason.P_ENG_HIGH: "engine power above P_eng,max",
        Reason.T_GEN_HIGH: "generator temperature above T_gen,max",
        Reason.SOC_FINAL: "final SOC outside the terminal window",
    }
)


def reason_name(code: int) -> str:
    """The enum name of a reason code (``"SOC_LOW"``)."""
    return Reason(int(code)).name
