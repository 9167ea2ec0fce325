"""The sensitivity study's outputs: tornado charts, what flips which finding, and why.

From the findings of every variant (:func:`agents.sensitivity.findings_frame`), written
into the study's folder:

- ``findings.csv``: every finding of every variant (its metric, criterion and verdict);
- ``tornado.csv``: per finding, mission and parameter, the metric at each value set
  against the base's, and whether the verdict flips (:func:`tornado_table`);
- ``flips.csv``: the parameter values that flip a verdict, with the value where the
  metric crosses the criterion, interpolated between the runs (:func:`flip_table`), and
  ``flip_summary.csv``: per parameter, the findings it flips (:func:`flip_summary`);
- ``explanations.json``: each finding on which the base disagrees with the paper, the
  readings that bring it into agreement, or "no variant flips it" with the variant that
  comes closest (:func:`explanations`);
- ``tornado_<finding>.png``: one chart per finding, a panel per mission
  (:func:`tornado_figure`);
- ``heat_curves.csv`` and ``heat_curves.png``: ExMS 2's running cost against P_gen at T0
  under every variant, with its lower convex hull (:func:`heat_curve_figure`), the
  evidence for the P_gen findings;
- ``variants.csv``: what each variant changes and what its genset maps say (the fits'
  errors, where ExMS 2's running cost is least; :func:`variant_table`).

:func:`sensitivity_section` gives the HTML of the study for a report page.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pandas as pd

from agents.reports import html
from agents.reports.plotting import pyplot, save

__all__ = ["NO_FLIP", "explanations", "flip_summary", "flip_table", "heat_curve_figure", "heat_curves",
           "lower_hull", "sensitivity_section", "tornado_figure", "tornado_table", "variant_table",
           "write_sensitivity"]  # fmt: skip

#: what an explanation says of a disagreement no variant brings into agreement
NO_FLIP = "no variant flips it"
_OP_TEXT = {"<=": "≤", "<": "<", ">=": "≥", ">": ">", "==": "="}


def _number(v: Any) -> float | None:
    if isinstance(v, bool) or not isinstance(v, int | float):
        return None
    return None if math.isnan(v) else float(v)


def tornado_table(frame: pd.DataFrame) -> pd.DataFrame:
    """One row per (finding, mission, parameter, value): the variant's metric and verdict
    beside the base's (``base_metric``, ``base_verdict``), ``delta`` (numeric metrics)
    and ``flips`` (the verdict differs from the base's; a finding the base lacks, or the
    variant lacks, never flips)."""
    base = frame[frame["parameter"] == ""].set_index(["finding", "mission"])
    rows = []
    for r in frame[frame["parameter"] != ""].to_dict("records"):
        key = (r["finding"], r["mission"])
        b = base.loc[key] if key in base.index else None
        bm = None if b is None else b["metric_value"]
        bv = None if b is None else bool(b["verdict"])
        m, n = _number(r["metric_value"]), _number(bm)
        rows.append({**r, "base_metric": bm, "base_verdict": bv,
                     "delta": m - n if m is not None and n is not None else None,
                     "flips": bv is not None and bool(r["verdict"]) != bv})  # fmt: skip
    cols = ["finding", "mission", "claim", "metric", "unit", "op", "target", "parameter",
            "label", "value", "base_value", "metric_value", "measured", "verdict",
            "base_metric", "base_verdict", "delta", "flips"]  # fmt: skip
    return pd.DataFrame(rows, columns=cols)


def _crossing(points: list[tuple[Any, Any, bool]], target: Any, value: Any) -> float | None:
    """Where the metric meets the criterion on the way from the base to ``value``:
    ``points`` are the parameter's (value, metric, verdict), the base's first; the first
    pair of neighbouring values along the way whose verdicts differ is interpolated
    linearly. ``None`` for a switch, a non-numeric metric or a metric not measured."""
    c = _number(target)
    if c is None or _number(value) is None or _number(points[0][0]) is None:
        return None
    x0, x1 = float(points[0][0]), float(value)
    way = sorted((p for p in points if min(x0, x1) <= float(p[0]) <= max(x0, x1)),
                 key=lambda p: abs(float(p[0]) - x0))  # fmt: skip
    for (xa, ma, va), (xb, mb, vb) in zip(way, way[1:], strict=False):
        a, b = _number(ma), _number(mb)
        if va != vb:
            if a is None or b is None or a == b:
                return None
            return float(xa) + (c - a) * (float(xb) - float(xa)) / (b - a)
    return None


def flip_table(tornado: pd.DataFrame) -> pd.DataFrame:
    """The variants that flip a verdict: parameter, value, finding, mission, the metric
    at the base and at the value (empty where the variant cannot measure it: the DP
    refused a strategy the finding needs), the verdicts, and ``crossing``: the parameter
    value at which the metric meets the criterion, interpolated linearly between the
    neighbouring runs on the way from the base (empty for a switch)."""
    rows = []
    for (_, _, _), g in tornado.groupby(["finding", "mission", "parameter"], sort=False):
        first = g.iloc[0]
        points = [(first["base_value"], first["base_metric"], first["base_verdict"])]
        points += list(zip(g["value"], g["metric_value"], g["verdict"], strict=True))
        for r in g[g["flips"]].to_dict("records"):
            rows.append({"parameter": r["parameter"], "label": r["label"], "value": r["value"],
                         "finding": r["finding"], "mission": r["mission"], "unit": r["unit"],
                         "criterion": f"{_OP_TEXT.get(r['op'], r['op'])} {r['target']}",
                         "base_metric": r["base_metric"], "metric_value": r["metric_value"],
                         "measured": r["measured"], "base_verdict": r["base_verdict"],
                         "verdict": r["verdict"],
                         "crossing": _crossing(points, r["target"], r["value"])})  # fmt: skip
    cols = ["parameter", "label", "value", "finding", "mission", "unit", "criterion",
            "base_metric", "metric_value", "measured", "base_verdict", "verdict",
            "crossing"]  # fmt: skip
    return pd.DataFrame(rows, columns=cols)


def flip_summary(flips: pd.DataFrame, parameters: list[str] | None = None) -> pd.DataFrame:
    """One row per parameter: the findings whose verdict it flips, each with the values
    that flip it (``→ agrees`` or ``→ disagrees``) and the estimated crossing; ``—`` for a
    parameter that flips none (``parameters``: every parameter of the study, in order)."""
    names = list(dict.fromkeys([*(parameters or []), *flips["parameter"]]))
    rows = []
    for name in names:
        mine = flips[flips["parameter"] == name]
        items = []
        for (finding, mission), g in mine.groupby(["finding", "mission"], sort=False):
            at = ", ".join(_value_text(v) for v in g["value"])
            turn = "agrees" if bool(g["verdict"].iloc[0]) else "disagrees"
            cross = [c for c in g["crossing"] if _number(c) is not None]
            where = f", crossing ≈ {_value_text(cross[0])}" if cross else ""
            items.append(f"{finding} ({mission}) at {at} → {turn}{where}")
        rows.append({"parameter": name, "flips": "; ".join(items) or "—"})
    return pd.DataFrame(rows, columns=["parameter", "flips"])


def _distance(r: Mapping[str, Any]) -> float:
    m, c = _number(r["metric_value"]), _number(r["target"])
    return math.inf if m is None or c is None else abs(m - c)


def explanations(tornado: pd.DataFrame, frame: pd.DataFrame) -> list[dict[str, Any]]:
    """Each finding (and mission) on which the base disagrees with the paper: the
    readings (parameter and value) that flip it, with their metric and crossing
    (:func:`flip_table`); or :data:`NO_FLIP` and the variant whose metric comes closest
    to the criterion."""
    base = frame[(frame["parameter"] == "") & ~frame["verdict"].astype(bool)]
    table = flip_table(tornado)
    out = []
    for b in base.to_dict("records"):
        mine = tornado[(tornado["finding"] == b["finding"]) & (tornado["mission"] == b["mission"])]
        flips = table[(table["finding"] == b["finding"]) & (table["mission"] == b["mission"])]
        entry: dict[str, Any] = {
            "finding": b["finding"], "mission": b["mission"], "claim": b["claim"],
            "unit": b["unit"], "criterion": {"op": b["op"], "value": b["target"]},
            "base_metric": b["metric_value"],
            "readings": [{"parameter": r["parameter"], "label": r["label"], "value": r["value"],
                          "metric_value": r["metric_value"], "measured": r["measured"],
                          "crossing": r["crossing"]}
                         for r in flips.to_dict("records")],
        }  # fmt: skip
        if flips.empty:
            entry["evidence"] = NO_FLIP
            rec = min(mine.to_dict("records"), key=_distance, default=None)
            if rec is not None and math.isfinite(_distance(rec)):
                entry["closest"] = {"parameter": rec["parameter"], "value": rec["value"],
                                    "metric_value": rec["metric_value"]}  # fmt: skip
        else:
            entry["evidence"] = "; ".join(
                f"{r['parameter']}={_value_text(r['value'])}: "
                + (_value_text(r["metric_value"]) if r["measured"] else "not measured")
                for r in entry["readings"])  # fmt: skip
        out.append(entry)
    return out


def _value_text(v: Any) -> str:
    """A parameter's value, short: ``150k`` for 150,000, ``0.5``, ``text``."""
    n = _number(v)
    if n is None:
        return str(v)
    if abs(n) >= 1e4:
        return f"{n / 1e3:.4g}k"
    return f"{n:.4g}"


def _panel(ax: Any, mine: pd.DataFrame) -> None:
    """One mission's bars (see :func:`tornado_figure`)."""
    base = _number(mine["base_metric"].iloc[0])
    measured = mine[[_number(v) is not None for v in mine["metric_value"]]]

    def swing(p: str) -> float:
        vals = measured.loc[measured["parameter"] == p, "metric_value"].astype(float)
        if vals.empty:
            return -1.0
        return float(abs(vals - base).max()) if base is not None else float(vals.max() - vals.min())

    order = sorted(dict.fromkeys(mine["parameter"]), key=swing)
    for y, p in enumerate(order):
        g = mine[mine["parameter"] == p]
        vals = [float(v) for v in g["metric_value"] if _number(v) is not None]
        vals += [base] if base is not None else []
        if vals:
            ax.plot([min(vals), max(vals)], [y, y], color="#9bb7d4", lw=8, solid_capstyle="butt")
        lost = []
        for r in g.to_dict("records"):
            color = "#c0392b" if r["flips"] else "#34495e"
            if _number(r["metric_value"]) is None:
                lost.append(_value_text(r["value"]))
                continue
            ax.plot(float(r["metric_value"]), y, "o", color=color, ms=5)
            ax.annotate(_value_text(r["value"]), (float(r["metric_value"]), y),
                        textcoords="offset points", xytext=(0, 6), ha="center", fontsize=7,
                        color=color)  # fmt: skip
        if lost:
            ax.annotate(f"{', '.join(lost)}: not measured (DP refused or no total)", (1.0, y),
                        xycoords=("axes fraction", "data"), xytext=(-4, -9),
                        textcoords="offset points", ha="right", fontsize=7,
                        color="#c0392b")  # fmt: skip
    if base is not None:
        ax.axvline(base, color="black", lw=1, label="base")
    first = mine.iloc[0]
    target = _number(first["target"])
    if target is not None:
        ax.axvline(target, color="#c0392b", ls="--", lw=1,
                   label=f"paper: {_OP_TEXT.get(first['op'], first['op'])} {target:g}")  # fmt: skip
    ax.set_yticks(range(len(order)))
    ax.set_yticklabels(order, fontsize=8)
    ax.set_ylim(-0.7, len(order) - 0.3)
    ax.set_title(str(first["mission"]), fontsize=9)
    unit = f" [{first['unit']}]" if first["unit"] else ""
    ax.set_xlabel(f"{first['finding']}{unit}", fontsize=8)
    ax.legend(fontsize=7, loc="best")


def tornado_figure(tornado: pd.DataFrame, finding: str, path: str | Path) -> Path | None:
    """The tornado chart of one finding: a panel per mission, a bar per parameter from
    the least to the greatest metric over the base and the parameter's values (the
    widest swing on top), each value a labelled dot (red where the verdict flips), a
    value whose runs cannot measure the finding named at the right, the base as a black
    line and the paper's criterion as a dashed red line. ``None`` for a finding without
    a numeric metric (solved or refused)."""
    rows = tornado[tornado["finding"] == finding]
    if rows.empty or all(_number(v) is None for v in [*rows["metric_value"], *rows["base_metric"]]):
        return None
    missions = list(dict.fromkeys(rows["mission"]))
    n_params = rows["parameter"].nunique()
    fig, axes = pyplot().subplots(1, len(missions), figsize=(5.2 * len(missions),
                                  0.5 * n_params + 2), squeeze=False)  # fmt: skip
    for ax, mission in zip(axes[0], missions, strict=True):
        _panel(ax, rows[rows["mission"] == mission])
    claim = rows.iloc[0]["claim"]
    return save(fig, path, f"{claim} — one parameter at a time (red: the verdict flips)")


def lower_hull(x: Any, y: Any) -> list[int]:
    """The indices of the vertices of the lower convex hull of the points (x, y), x
    increasing: where a strategy that alternates between powers to deliver a mean power
    at least running cost would sit.

    >>> lower_hull([0, 1, 2, 3], [1.0, 3.0, 4.0, 5.0])
    [0, 3]
    >>> lower_hull([0, 1, 2], [1.0, 0.5, 2.0])
    [0, 1, 2]
    """
    hull: list[int] = []
    for k in range(len(x)):
        while len(hull) >= 2:
            (i, j) = hull[-2], hull[-1]
            cross = (x[j] - x[i]) * (y[k] - y[i]) - (y[j] - y[i]) * (x[k] - x[i])
            if cross > 0:
                break
            hull.pop()
        hull.append(k)
    return hull


def heat_curves(variants: list[Any]) -> pd.DataFrame:
    """The running cost of ExMS 2 along its line at T0, |X_heat,genset| against P_gen
    (the paper's Fig. 12), for every variant: ``variant``, ``parameter``, ``value``,
    ``p_gen_kw``, ``heat_kw`` and ``on_hull`` (a vertex of the curve's lower convex
    hull, :func:`lower_hull`); ``variants`` are :class:`agents.sensitivity_spec.Variant`."""
    import numpy as np

    from agents.sensitivity_spec import variant_maps

    rows = []
    for v in variants:
        maps = variant_maps(v)
        if maps is None:  # no operating lines: the variant's runs say why
            continue
        p = maps.p_gen_w / 1e3
        h = np.abs(maps.line("heat_exergy")["x_heat_genset_w"][0]) / 1e3
        hull = set(lower_hull(p, h))
        rows += [{"variant": v.name, "parameter": v.parameter, "value": v.value,
                  "p_gen_kw": float(p[k]), "heat_kw": float(h[k]), "on_hull": k in hull}
                 for k in range(p.size)]  # fmt: skip
    return pd.DataFrame(rows)


def variant_table(variants: list[Any]) -> pd.DataFrame:
    """One row per variant: what it changes, its configuration's digest, and what its
    genset maps say: the RMSE of each polynomial fit (§3.5; the paper's 2.50, 3.66 and
    2.43 %), and where ExMS 2's running cost at T0 is least (``heat_min_at_kw``,
    ``heat_min_kw``; the paper: 2.4 kW near 10 kW). A variant without operating lines
    has none of these."""
    from agents.sensitivity_spec import variant_maps
    from exms_gym.objectives import OBJECTIVES

    rows = []
    for v in variants:
        row: dict[str, Any] = {"variant": v.name, "parameter": v.parameter, "value": v.value,
                               "overrides": json.dumps(v.overrides, default=str),
                               "config_digest": v.cfg.digest()}  # fmt: skip
        maps = variant_maps(v)
        if maps is not None:
            row.update({f"fit_rmse_pct_{o}": float(maps.fits[o].rmse_pct) for o in OBJECTIVES})
            heat = abs(maps.line("heat_exergy")["x_heat_genset_w"][0])
            k = int(heat.argmin())
            row.update(p_gen_min_kw=float(maps.p_gen_w[0]) / 1e3,
                       heat_min_at_kw=float(maps.p_gen_w[k]) / 1e3,
                       heat_min_kw=float(heat[k]) / 1e3)  # fmt: skip
        rows.append(row)
    return pd.DataFrame(rows)


def heat_curve_figure(curves: pd.DataFrame, path: str | Path) -> Path:
    """The running cost of ExMS 2 at T0 against P_gen for every variant, the vertices of
    each curve's lower convex hull marked, beside the paper's least value (2.4 kW near
    10 kW, §4 and Fig. 12): a curve that rises from P_gen = 0 with its hull from idle to
    high power makes the optimum alternate between idling and high power."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(12.0, 4.8))
    for k, ax in enumerate(axes):
        for name, g in curves.groupby("variant", sort=False):
            base = name == "base"
            (line,) = ax.plot(g["p_gen_kw"], g["heat_kw"], lw=2.2 if base else 0.9,
                              color="black" if base else None, label=str(name))  # fmt: skip
            hull = g[g["on_hull"]]
            ax.plot(hull["p_gen_kw"], hull["heat_kw"], "o", ms=4, color=line.get_color())
        ax.plot([10.0], [2.4], "*", ms=14, color="#c0392b", label="paper: least 2.4 kW near 10 kW")
        ax.axvspan(0, 8, color="#f6d5d5", alpha=0.6, label="P_gen < 8 kW, which ExMS 2 avoids")
        ax.set_xlabel("P_gen [kW]")
        ax.set_ylabel("|X_heat,genset| on the ExMS 2 line at T0 [kW]")
        if k == 1:  # the low powers, where the paper's curve has its least value
            low = curves[curves["p_gen_kw"] <= 30]["heat_kw"]
            ax.set_xlim(0, 30)
            ax.set_ylim(0, float(low.max()) * 1.05 if len(low) else None)
            ax.legend(fontsize=7, ncol=2)
        else:
            ax.axvspan(11, 110, color="#d5e3f6", alpha=0.5, label="11-110 kW")
    return save(
        fig,
        path,
        "ExMS 2's running cost (Fig. 12) under each variant; dots: the "
        "vertices of its lower convex hull",
    )


def write_sensitivity(
    out: str | Path, frame: pd.DataFrame, meta: Mapping[str, Any],
    curves: pd.DataFrame | None = None, variants: pd.DataFrame | None = None,
) -> Path:  # fmt: skip
    """Write every output of the study into ``out`` (see the module's docstring),
    ``sensitivity.json`` (``meta``: the study, the base, the run time) and, given them,
    the variants' heat-exergy curves (:func:`heat_curves`: ``heat_curves.csv`` and
    ``heat_curves.png``) and their table (:func:`variant_table`: ``variants.csv``);
    returns ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    frame.to_csv(out / "findings.csv", index=False)
    tornado = tornado_table(frame)
    tornado.to_csv(out / "tornado.csv", index=False)
    flips = flip_table(tornado)
    flips.to_csv(out / "flips.csv", index=False)
    flip_summary(flips, list(meta.get("parameters", {}))).to_csv(out / "flip_summary.csv",
                                                                  index=False)  # fmt: skip
    text = json.dumps(explanations(tornado, frame), indent=1, ensure_ascii=False, default=str)
    (out / "explanations.json").write_text(text + "\n", encoding="utf-8")
    figures = {}
    for finding in dict.fromkeys(tornado["finding"]):
        made = tornado_figure(tornado, finding, out / f"tornado_{finding}.png")
        if made is not None:
            figures[finding] = made.name
    if curves is not None:
        curves.to_csv(out / "heat_curves.csv", index=False)
        figures["heat_curves"] = heat_curve_figure(curves, out / "heat_curves.png").name
    if variants is not None:
        variants.to_csv(out / "variants.csv", index=False)
    meta = {**meta, "figures": figures}
    (out / "sensitivity.json").write_text(json.dumps(meta, indent=1, default=str) + "\n")
    return out


def sensitivity_section(
    folder: str | Path, root: str | Path | None = None, *,
    title: str = "Sensitivity of the findings",
) -> list[str]:  # fmt: skip
    """The study in ``folder`` as HTML parts for a report page: its ``title`` (a heading)
    and what was run (the first two parts), the flips, the explanations of the base's
    disagreements and the tornado charts (their paths relative to ``root``, the page's
    folder; default ``folder``)."""
    folder = Path(folder)
    root = Path(root) if root is not None else folder
    meta = json.loads((folder / "sensitivity.json").read_text())
    flips = pd.read_csv(folder / "flips.csv")
    expl = json.loads((folder / "explanations.json").read_text(encoding="utf-8"))
    lead = (f"One parameter at a time around the {meta.get('base', 'default')} profile: "
            f"{meta.get('variants', '?')} variants, each solving "
            f"{', '.join(meta.get('missions', []))} for "
            f"{', '.join(meta.get('objectives', []))} by DP on the {meta.get('grid')} grid "
            f"({meta.get('runs', '?')} solves; the runs took {meta.get('run_time_s', 0) / 60:.0f} "
            f"min, their own wall times summing to {meta.get('runs_wall_s', 0) / 60:.0f} min).")  # fmt: skip
    parts = [f"<h2>{html.escape(title)}</h2>", f"<p class='lead'>{html.escape(lead)}</p>"]
    parts.append("<h3>Which parameter flips which finding</h3>")
    parts.append(html.table(pd.read_csv(folder / "flip_summary.csv")))
    parts.append("<h3>Every flip</h3>")
    shown = flips.drop(columns=["label"]) if "label" in flips else flips
    parts.append(html.table(shown) if len(flips) else "<p>No variant flips any verdict.</p>")
    parts.append("<h3>The base's disagreements with the paper, and their readings</h3>")
    rows = pd.DataFrame([{"finding": e["finding"], "mission": e["mission"],
                          "base": e["base_metric"], "evidence": e["evidence"],
                          "closest": json.dumps(e.get("closest", ""), default=str)}
                         for e in expl])  # fmt: skip
    parts.append(html.table(rows) if len(rows) else "<p>The base agrees on every finding.</p>")
    if (folder / "variants.csv").is_file():
        parts.append("<h3>The variants and their genset maps</h3>")
        parts.append(html.table(pd.read_csv(folder / "variants.csv").drop(columns=["overrides"])))
    for finding, name in meta.get("figures", {}).items():
        src = (folder / name).relative_to(root).as_posix() if folder != root else name
        caption = (f"Tornado: {finding}" if finding != "heat_curves" else
                   "ExMS 2's running cost at T0 against P_gen under each variant")  # fmt: skip
        parts.append(html.image(src, caption, wide=finding == "heat_curves"))
    return parts
