"""The paper's findings (§3.4, §4, §5) set against ours, as data.

Every finding is a row of ``findings.json``: what the paper claims, what we measure (a
metric with its unit), the paper's statement, a machine-readable criterion and our value.
The verdict is never written by hand: it is :func:`holds` of the value and the criterion,
so a different number gives a different verdict, and a file read back is checked against
it (:func:`read_findings`).

Row keys (:data:`ROW_KEYS`): ``profile`` and ``config_digest`` (the vehicle), ``grid`` and
``horizon_s`` (the DP grid and the missions' cut, ``None``: whole), ``mission`` (a
mission's name, or ``"maps"`` for a finding of the operating lines), ``finding`` (a stable
id, :data:`CLAIMS`), ``claim``, ``metric`` (``{"name", "unit"}``), ``paper``,
``criterion`` (``{"op", "value"}``, ``op`` one of :data:`OPS`), ``value`` (a number,
``"solved"``/``"refused"``, or ``None`` where it could not be measured) and ``verdict``;
a row may also hold ``detail``, the numbers behind its value in words.

A finding whose value could not be measured (a total that is NaN: a polynomial fit that
gives no total, :data:`agents.reports.totals.NOT_EVALUABLE`) is *not evaluable*
(:func:`evaluable`): its value is ``None``, its ``detail`` says why, and its verdict is
false as :func:`holds` says, but the report shows it as "not evaluable", neither met nor
not met, and counts it apart.

Where the paper does not say how a total was evaluated, both readings are findings of
their own: *model-evaluated* (the simulated trajectory on the model's own tables, the
totals of ``summary.json``) and *polynomial-evaluated* (the §3.5 fits along the
strategy's operating line, what the DP optimized; :mod:`agents.reports.totals`).
"""

from __future__ import annotations

import json
import math
import operator
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import pandas as pd

from agents.reports.totals import NOT_EVALUABLE
from exms_gym.objectives import OBJECTIVES

__all__ = [
    "CLAIMS",
    "MUNSON",
    "NOT_EVALUABLE_TEXT",
    "OPS",
    "ROW_KEYS",
    "Claim",
    "Finding",
    "criterion_text",
    "evaluable",
    "finding_details",
    "findings",
    "findings_rows",
    "findings_table",
    "holds",
    "map_findings",
    "read_findings",
    "write_findings",
]

#: what the findings table shows for a row without a value (:func:`evaluable`)
NOT_EVALUABLE_TEXT = "not evaluable"
#: the paper's three missions, in its order
MUNSON = ("munson", "munson-slope", "munson-slope-aux40")

#: the comparisons of a criterion
OPS: Mapping[str, Callable[[Any, Any], bool]] = MappingProxyType(
    {"<=": operator.le, "<": operator.lt, ">=": operator.ge, ">": operator.gt,
     "==": operator.eq}
)  # fmt: skip

#: the keys of a row of ``findings.json``, in order
ROW_KEYS = ("profile", "config_digest", "grid", "horizon_s", "mission", "finding", "claim",
            "metric", "paper", "criterion", "value", "verdict")  # fmt: skip


def holds(value: Any, criterion: Mapping[str, Any]) -> bool:
    """The verdict: whether ``value`` meets ``criterion`` (``{"op", "value"}``).

    A value that could not be measured (``None``, NaN) meets no criterion; a number is
    never equal to a word.

    Raises:
        ValueError: an unknown ``op``.
    """
    op = criterion["op"]
    if op not in OPS:
        raise ValueError(f"unknown criterion op {op!r}; expected one of {', '.join(OPS)}")
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return False
    target = criterion["value"]
    if isinstance(value, str) != isinstance(target, str):
        return False
    return bool(OPS[op](value, target))


@dataclass(frozen=True)
class Claim:
    """One of the paper's claims: its id, text, what measures it, and the criterion."""

    finding: str
    claim: str
    metric: str
    unit: str
    paper: str
    op: str
    target: float | str

    @property
    def criterion(self) -> dict[str, Any]:
        return {"op": self.op, "value": self.target}


def _claims(*items: Claim) -> Mapping[str, Claim]:
    return MappingProxyType({c.finding: c for c in items})


_SHORT = {"fuel": "EMS", "exergy_destruction": "ExMS 1", "heat_exergy": "ExMS 2"}
_MODEL = "model-evaluated (the simulated trajectory on the model's tables)"
_POLY = "polynomial-evaluated (the §3.5 fits along each strategy's line, as the DP optimized)"
_TABLE = "both strategies solved on the raw tables, model-evaluated"

#: every finding the report checks, by its id
CLAIMS = _claims(
    Claim("exms1_vs_ems_fuel", "ExMS 1 burns hardly more fuel than the EMS",
          f"fuel of ExMS 1 against the EMS, {_MODEL}", "%", "at most +0.5 % (§5)", "<=", 0.5),
    Claim("exms1_vs_ems_fuel_poly", "ExMS 1 burns hardly more fuel than the EMS",
          f"fuel of ExMS 1 against the EMS, {_POLY}", "%", "at most +0.5 % (§5)", "<=", 0.5),
    Claim("exms1_vs_ems_fuel_table", "ExMS 1 burns hardly more fuel than the EMS",
          f"fuel of ExMS 1 against the EMS, {_TABLE}", "%", "at most +0.5 % (§5)", "<=", 0.5),
    Claim("exms1_vs_ems_destruction", "ExMS 1 destroys less exergy than the EMS",
          f"|X_dest,genset| of ExMS 1 against the EMS, {_MODEL}", "%",
          "below the EMS's, up to −2.5 % (§5)", "<", 0.0),
    Claim("exms1_vs_ems_destruction_poly", "ExMS 1 destroys less exergy than the EMS",
          f"|X_dest,genset| of ExMS 1 against the EMS, {_POLY}", "%",
          "below the EMS's, up to −2.5 % (§5)", "<", 0.0),
    Claim("exms1_vs_ems_destruction_table", "ExMS 1 destroys less exergy than the EMS",
          f"|X_dest,genset| of ExMS 1 against the EMS, {_TABLE}", "%",
          "below the EMS's, up to −2.5 % (§5)", "<", 0.0),
    Claim("exms1_solved", "ExMS 1 has a DP solution on the mission",
          "the DP of ExMS 1: solved or refused as infeasible", "", "solved (Fig. 24)", "==",
          "solved"),
    Claim("exms2_vs_ems_heat", "ExMS 2 emits far less heat exergy than the EMS",
          f"|X_heat,genset| of ExMS 2 against the EMS, {_MODEL}", "%",
          "over 19 % less (§5)", "<=", -19.0),
    Claim("exms2_vs_ems_fuel", "ExMS 2 burns much more fuel than the EMS",
          f"fuel of ExMS 2 against the EMS, {_MODEL}", "%", "at least 13 % more (§5)", ">=",
          13.0),
    Claim("exms2_vs_ems_destruction", "ExMS 2 destroys much more exergy than the EMS",
          f"|X_dest,genset| of ExMS 2 against the EMS, {_MODEL}", "%",
          "at least 14 % more (§5)", ">=", 14.0),
    Claim("heat_line_faster", "The heat-exergy line runs the engine faster than the fuel line",
          "mean engine speed along the ExMS 2 line minus along the EMS line, over the P_gen "
          "range at T0", "rpm", "at higher speeds (§3.4, Figs. 7, 9)", ">", 0.0),
    Claim("heat_eng_above_heat_gen", "|X_heat,eng| exceeds |X_heat,gen| at every point",
          "least |X_heat,eng| minus largest |X_heat,gen| along the three lines, every P_gen "
          "and node temperature", "kW", "2.4 kW > 1.5 kW (§4)", ">", 0.0),
    Claim("exms2_hottest", "ExMS 2 runs the generator hottest",
          "T_gen,max of ExMS 2 minus the highest of the other strategies'", "K",
          "ExMS 2 highest (§4, Fig. 19)", ">", 0.0),
    Claim("t_gen_below_40", "No strategy heats the generator to 40 °C",
          "highest T_gen,max of the strategies", "°C", "below 40 °C (§4, Fig. 19)", "<", 40.0),
    Claim("exms2_below_8kw", "ExMS 2 avoids P_gen below 8 kW",
          "share of the mission with P_gen < 8 kW under ExMS 2", "%",
          "always avoided (§4, Fig. 18)", "<=", 5.0),
    Claim("exms2_11_110kw", "ExMS 2 avoids P_gen between 11 and 110 kW",
          "share of the mission with 11 kW < P_gen < 110 kW under ExMS 2", "%",
          "completely avoided (§4, Fig. 21)", "<=", 5.0),
)  # fmt: skip


@dataclass(frozen=True)
class Finding:
    """One claim measured on one mission (or on the maps); the verdict follows the value."""

    finding: str
    mission: str
    value: float | str | None
    detail: str = field(default="", compare=False)

    @property
    def claim(self) -> Claim:
        return CLAIMS[self.finding]

    @property
    def verdict(self) -> bool:
        return holds(self.value, self.claim.criterion)


def _rel(a: float, b: float) -> float:
    """Relative change of ``a`` against ``b``, in percent."""
    return (a - b) / b * 100.0


def _nan(v: Any) -> bool:
    return v is None or (isinstance(v, float) and math.isnan(v))


def _against_ems(
    mission: str, ids: Sequence[str], ems: Mapping | None, other: Mapping | None,
    keys: Sequence[str], name: str, why: str = "",
) -> list[Finding]:  # fmt: skip
    """``other`` (the strategy ``name``) against the EMS on each of ``keys`` (totals of a
    summary), one finding per id; none when either is missing. A total that is NaN gives
    a finding without a value (not evaluable), its detail naming the total and ``why``."""
    if ems is None or other is None:
        return []
    out = []
    for i, k in zip(ids, keys, strict=True):
        lost = [s for s, d in (("EMS", ems), (name, other)) if _nan(d[k])]
        if lost:
            because = f": {why}" if why else ""
            out.append(Finding(i, mission, None, detail=f"not evaluable: the {k} total of "
                               f"{' and '.join(lost)} is not a number{because}"))  # fmt: skip
        else:
            out.append(Finding(i, mission, _rel(other[k], ems[k])))
    return out


def _share(mask: Any) -> float:
    return float(np.mean(np.asarray(mask)) * 100.0)


def findings(
    summaries: Mapping[tuple[str, str], Mapping[str, Any]],
    trajectories: Mapping[tuple[str, str], pd.DataFrame],
    failures: Mapping[tuple[str, str, str], str] | None = None,
) -> list[Finding]:
    """The findings of the DP results over the missions present.

    Args:
        summaries: per (mission, result name), the DP summary; the result name is the
            objective, or ``<objective>_table`` for the raw-table costs. A summary may hold
            ``"poly"``: the polynomial-evaluated totals (:func:`agents.reports.totals.
            poly_totals`), which give the ``*_poly`` findings.
        trajectories: per (mission, result name), the trajectory (``p_gen_w`` is read).
        failures: per (mission, objective, costs), why the DP refused the problem.
    """
    failures = failures or {}
    out: list[Finding] = []
    named = {m for m, _ in summaries} | {m for m, _, _ in failures}
    for m in sorted(named, key=lambda m: (MUNSON.index(m) if m in MUNSON else len(MUNSON), m)):
        ems = summaries.get((m, "fuel"))
        ex1 = summaries.get((m, "exergy_destruction"))
        ex2 = summaries.get((m, "heat_exergy"))
        totals = ("fuel_kg", "exergy_destruction_mj")
        out += _against_ems(m, ("exms1_vs_ems_fuel", "exms1_vs_ems_destruction"), ems, ex1,
                            totals, "ExMS 1")  # fmt: skip
        out += _against_ems(m, ("exms1_vs_ems_fuel_poly", "exms1_vs_ems_destruction_poly"),
                            ems and ems.get("poly"), ex1 and ex1.get("poly"), totals, "ExMS 1",
                            NOT_EVALUABLE)  # fmt: skip
        out += _against_ems(m, ("exms1_vs_ems_fuel_table", "exms1_vs_ems_destruction_table"),
                            summaries.get((m, "fuel_table")),
                            summaries.get((m, "exergy_destruction_table")), totals,
                            "ExMS 1")  # fmt: skip
        if ex1 is not None or (m, "exergy_destruction", "poly") in failures:
            out.append(Finding("exms1_solved", m, "solved" if ex1 is not None else "refused"))
        out += _against_ems(m, ("exms2_vs_ems_heat", "exms2_vs_ems_fuel",
                                "exms2_vs_ems_destruction"), ems, ex2,
                            ("heat_exergy_mj", "fuel_kg", "exergy_destruction_mj"),
                            "ExMS 2")  # fmt: skip
        t_max = {o: summaries[(m, o)]["t_gen_max_c"] for o in OBJECTIVES if (m, o) in summaries}
        others = [t for o, t in t_max.items() if o != "heat_exergy"]
        if ex2 is not None and others:
            out.append(Finding("exms2_hottest", m, t_max["heat_exergy"] - max(others),
                               detail=", ".join(f"{_SHORT[o]} {t:.1f} °C"
                                                for o, t in t_max.items())))  # fmt: skip
        if m == "munson-slope" and t_max:
            out.append(Finding("t_gen_below_40", m, max(t_max.values())))
        traj = trajectories.get((m, "heat_exergy"))
        if traj is not None and m == "munson-slope":
            out.append(Finding("exms2_below_8kw", m, _share(traj["p_gen_w"] < 8e3)))
        if traj is not None and m == "munson-slope-aux40":
            p = traj["p_gen_w"]
            out.append(Finding("exms2_11_110kw", m, _share((p > 11e3) & (p < 110e3))))
    return out


def map_findings(maps: Any) -> list[Finding]:
    """The findings of the operating lines (mission ``"maps"``), from
    :class:`exms_gym.maps.GensetMaps`."""
    heat = maps.line("heat_exergy")["speed_rpm"][0]
    fuel = maps.line("fuel")["speed_rpm"][0]
    eng = min(float(np.min(np.abs(maps.line(o)["eng_x_heat_w"]))) for o in OBJECTIVES)
    gen = max(float(np.max(np.abs(maps.line(o)["gen_x_heat_w"]))) for o in OBJECTIVES)
    return [
        Finding("heat_line_faster", "maps", float(np.mean(heat) - np.mean(fuel)),
                detail=f"ExMS 2 line {np.mean(heat):.0f} rpm, EMS line {np.mean(fuel):.0f} rpm"),
        Finding("heat_eng_above_heat_gen", "maps", (eng - gen) / 1e3,
                detail=f"min |X_heat,eng| {eng / 1e3:.2f} kW, max |X_heat,gen| {gen / 1e3:.2f} kW"),
    ]  # fmt: skip


def _json_value(v: float | str | None) -> float | str | None:
    if isinstance(v, str) or v is None:
        return v
    v = float(v)
    return None if math.isnan(v) else v


def findings_rows(
    found: Sequence[Finding], *, profile: str, config_digest: str, grid: str,
    horizon_s: int | None,
) -> list[dict[str, Any]]:  # fmt: skip
    """The rows of ``findings.json`` (keys :data:`ROW_KEYS`) of one vehicle profile."""
    rows = []
    for f in found:
        c = f.claim
        value = _json_value(f.value)
        rows.append({"profile": profile, "config_digest": config_digest, "grid": grid,
                     "horizon_s": horizon_s, "mission": f.mission, "finding": c.finding,
                     "claim": c.claim, "metric": {"name": c.metric, "unit": c.unit},
                     "paper": c.paper, "criterion": c.criterion, "value": value,
                     "verdict": holds(value, c.criterion)})  # fmt: skip
        if f.detail:
            rows[-1]["detail"] = f.detail
    return rows


def write_findings(path: str | Path, rows: Sequence[Mapping[str, Any]]) -> Path:
    """Write ``rows`` as ``findings.json`` (a JSON list, one row per line); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = "[\n" + ",\n".join(json.dumps(r, ensure_ascii=False) for r in rows) + "\n]\n"
    path.write_text(text if rows else "[]\n", encoding="utf-8")
    return path


def read_findings(path: str | Path) -> list[dict[str, Any]]:
    """The rows of a ``findings.json``, each checked.

    Raises:
        ValueError: a row without a key of :data:`ROW_KEYS`, or whose verdict is not
            :func:`holds` of its own value and criterion (naming the row).
    """
    rows = json.loads(Path(path).read_text(encoding="utf-8"))
    if not isinstance(rows, list):
        raise ValueError(f"{path}: findings.json holds a list of rows")
    for i, r in enumerate(rows):
        missing = [k for k in ROW_KEYS if k not in r]
        if missing:
            raise ValueError(f"{path}: row {i} lacks {missing}")
        if r["verdict"] is not holds(r["value"], r["criterion"]):
            raise ValueError(f"{path}: row {i} ({r['profile']}, {r['mission']}, "
                             f"{r['finding']}): the verdict is not its value's")  # fmt: skip
    return rows


#: a criterion's comparison in words
_OP_TEXT = {"<=": "≤", "<": "<", ">=": "≥", ">": ">", "==": "="}


def _shown(value: Any, unit: str) -> str:
    from agents.reports.html import quantity

    return quantity(value, unit, signed=unit == "%", with_unit=True)


def evaluable(row: Mapping[str, Any]) -> bool:
    """Whether a row of ``findings.json`` has a value to judge (else: not evaluable)."""
    return row["value"] is not None


def criterion_text(criterion: Mapping[str, Any], unit: str) -> str:
    """A criterion in words: ``value ≤ +0.50 %``, ``value = solved``."""
    return f"value {_OP_TEXT[criterion['op']]} {_shown(criterion['value'], unit)}"


def _order(row: Mapping[str, Any]) -> tuple[int, int, str]:
    ids = list(CLAIMS)
    f, m = row["finding"], row["mission"]
    places = ("maps", *MUNSON)
    return (ids.index(f) if f in ids else len(ids), places.index(m) if m in places else
            len(places), m)  # fmt: skip


def findings_table(rows: Sequence[Mapping[str, Any]]) -> pd.DataFrame:
    """The rows of ``findings.json`` pivoted: one row per (finding, mission), in the order
    of :data:`CLAIMS` and the missions; columns ``finding`` (the id), ``claim``, ``metric``
    (with its unit), ``mission``, ``paper``, ``test`` (the criterion in words), then one
    column per profile (in the order met) holding our value and ✓ (the criterion met) or
    ✗, or "not evaluable" (:func:`evaluable`); ``—`` where a profile has no such row."""
    profiles = list(dict.fromkeys(r["profile"] for r in rows))
    table: dict[tuple[str, str], dict[str, Any]] = {}
    for r in sorted(rows, key=_order):
        unit = r["metric"]["unit"]
        row = table.setdefault((r["finding"], r["mission"]), {
            "finding": r["finding"], "claim": r["claim"],
            "metric": r["metric"]["name"] + (f" [{unit}]" if unit else ""),
            "mission": r["mission"], "paper": r["paper"],
            "test": criterion_text(r["criterion"], unit),
            **{p: "—" for p in profiles}})  # fmt: skip
        row[r["profile"]] = (f"{_shown(r['value'], unit)} {'✓' if r['verdict'] else '✗'}"
                             if evaluable(r) else NOT_EVALUABLE_TEXT)  # fmt: skip
    columns = ["finding", "claim", "metric", "mission", "paper", "test", *profiles]
    return pd.DataFrame(list(table.values()), columns=columns)


def finding_details(rows: Sequence[Mapping[str, Any]]) -> dict[tuple[str, str, str], str]:
    """The details of the rows that have one, by (finding, mission, profile)."""
    return {(r["finding"], r["mission"], r["profile"]): r["detail"] for r in rows
            if r.get("detail")}  # fmt: skip
