"""The paper's findings (§4, §5) set against ours, computed from DP results.

Each finding states the paper's number, ours, and whether the direction agrees; nothing is
written by hand: the verdict is a predicate on our numbers, so a different result gives a
different verdict.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from exms_gym.objectives import OBJECTIVES

__all__ = ["MUNSON", "Finding", "findings", "findings_table"]

#: the paper's three missions, in its order
MUNSON = ("munson", "munson-slope", "munson-slope-aux40")


@dataclass(frozen=True)
class Finding:
    claim: str
    mission: str
    paper: str
    ours: str
    agrees: bool

    def as_row(self) -> dict[str, object]:
        return {
            "finding": self.claim,
            "mission": self.mission,
            "paper": self.paper,
            "ours": self.ours,
            "direction agrees": "yes" if self.agrees else "no",
        }


def _rel(a: float, b: float) -> float:
    """Relative change of ``a`` against ``b``, in percent."""
    return (a - b) / b * 100.0


def _exms1_findings(mission: str, label: str, ems: dict | None, ex1: dict | None) -> list[Finding]:
    """ExMS 1 against the EMS on fuel and destruction (none when either is missing)."""
    if ems is None or ex1 is None:
        return []
    fuel = _rel(ex1["fuel_kg"], ems["fuel_kg"])
    dest = _rel(ex1["exergy_destruction_mj"], ems["exergy_destruction_mj"])
    return [
        Finding(f"ExMS 1 vs EMS{label}: fuel", mission, "at most +0.5 %", f"{fuel:+.2f} %",
                fuel <= 0.5),
        Finding(f"ExMS 1 vs EMS{label}: exergy destruction", mission, "0 to −2.5 %",
                f"{dest:+.2f} %", dest <= 1e-6),
    ]  # fmt: skip


def findings(
    summaries: dict[tuple[str, str], dict], trajectories: dict[tuple[str, str], pd.DataFrame]
) -> list[Finding]:
    """Findings over the missions present in ``summaries`` (keyed by (mission, objective))."""
    out: list[Finding] = []
    missions = sorted({m for m, _ in summaries}, key=lambda m: (m not in MUNSON, m))
    for m in missions:
        ems = summaries.get((m, "fuel"))
        ex1 = summaries.get((m, "exergy_destruction"))
        ex2 = summaries.get((m, "heat_exergy"))
        if ems is None or ex2 is None:
            continue
        out += _exms1_findings(m, "", ems, ex1)
        out += _exms1_findings(m, ", raw-table costs", summaries.get((m, "fuel_table")),
                               summaries.get((m, "exergy_destruction_table")))  # fmt: skip
        d = _rel(ex2["heat_exergy_mj"], ems["heat_exergy_mj"])
        out.append(Finding("ExMS 2 vs EMS: heat exergy", m, "at least −19 %", f"{d:+.2f} %",
                           d < 0))  # fmt: skip
        d = _rel(ex2["fuel_kg"], ems["fuel_kg"])
        out.append(Finding("ExMS 2 vs EMS: fuel", m, "at least +13 %", f"{d:+.2f} %", d > 0))
        d = _rel(ex2["exergy_destruction_mj"], ems["exergy_destruction_mj"])
        out.append(Finding("ExMS 2 vs EMS: exergy destruction", m, "at least +14 %",
                           f"{d:+.2f} %", d > 0))  # fmt: skip
        t_max = {obj: summaries[(m, obj)]["t_gen_max_c"] for obj in OBJECTIVES
                 if (m, obj) in summaries}  # fmt: skip
        hottest = max(t_max, key=lambda o: t_max[o])
        out.append(Finding("ExMS 2 gives the highest generator temperature", m,
                           "ExMS 2 highest", f"highest: {hottest} "
                           f"({t_max[hottest]:.1f} °C)", hottest == "heat_exergy"))  # fmt: skip
        if m == "munson-slope":
            peak = max(t_max.values())
            out.append(Finding("no strategy exceeds 40 °C", m, "T_gen < 40 °C",
                               f"max {peak:.1f} °C", peak < 40.0))  # fmt: skip
        traj = trajectories.get((m, "heat_exergy"))
        if traj is not None and m == "munson-slope":
            share = float(np.mean(traj["p_gen_w"] < 8e3) * 100)
            out.append(Finding("ExMS 2 avoids P_gen below 8 kW", m, "0 % of the time",
                               f"{share:.1f} % of the time", share < 5.0))  # fmt: skip
        if traj is not None and m == "munson-slope-aux40":
            p = traj["p_gen_w"]
            share = float(np.mean((p > 11e3) & (p < 110e3)) * 100)
            out.append(Finding("ExMS 2 avoids P_gen between 11 and 110 kW", m,
                               "0 % of the time", f"{share:.1f} % of the time",
                               share < 5.0))  # fmt: skip
    return out


def findings_table(found: list[Finding]) -> pd.DataFrame:
    """One row per finding: the claim, the mission, the paper's number, ours, the verdict."""
    return pd.DataFrame([f.as_row() for f in found])
