"""``index.html`` of ``exms reproduce``: the paper reproduced, part by part.

The page shows what it is given (the vehicle's parameters and sources, the missions'
figures, the fits, the DP summaries, the findings, the evaluation) and the figures that
the parts wrote into the report's folder (``missions/``, ``maps/``, ``dp/<mission>/``).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pandas as pd

from agents.reports import html
from agents.reports.dp import machine_text
from agents.reports.findings import Finding, findings_table
from exms_gym.objectives import OBJECTIVES

__all__ = [
    "EVALUATION_COLUMNS",
    "PAPER_TABLE3_MIN",
    "dp_table",
    "evaluation_table",
    "table3",
    "vehicle_table",
    "write_index",
]

#: the paper's Table 3, in minutes, on a 64-core AMD EPYC 7713 with 512 GB
PAPER_TABLE3_MIN = {
    "munson": (416, 412, 417),
    "munson-slope": (392, 391, 390),
    "munson-slope-aux40": (382, 383, 387),
}
#: the columns of the evaluation's results shown on the page
EVALUATION_COLUMNS = ("mission", "objective", "policy", "objective_value_soc_corrected",
                      "gap_to_dp_pct", "infeasible_steps", "soc_final", "fuel_kg",
                      "wall_time_s")  # fmt: skip

Summaries = Mapping[tuple[str, str], Mapping[str, Any]]


def vehicle_table(values: Mapping[str, Any], sources: Mapping[str, str]) -> pd.DataFrame:
    """Every sourced parameter (``section.name``) of the vehicle with its value."""
    rows = []
    for key, src in sources.items():
        section, name = key.split(".")[:2]
        rows.append({"parameter": key, "value": values[section][name], "source": src})
    return pd.DataFrame(rows)


def dp_table(summaries: Summaries) -> pd.DataFrame:
    """One row per DP result, the polynomial-cost ones first."""
    order = sorted(summaries.items(), key=lambda kv: kv[0][1] not in OBJECTIVES)
    return pd.DataFrame(
        [{"mission": m, "objective": s["objective"], "costs": s["costs"],
          "fuel [kg]": s["fuel_kg"], "|X_dest,genset| [MJ]": s["exergy_destruction_mj"],
          "|X_heat,genset| [MJ]": s["heat_exergy_mj"], "SOC final": s["soc_final"],
          "T_gen max [°C]": s["t_gen_max_c"]}
         for (m, _), s in order]
    )  # fmt: skip


def table3(missions: list[str], summaries: Summaries, with_paper: bool) -> pd.DataFrame:
    """Solve times per mission and objective (ours in s; the paper's in min if asked and
    known for the mission)."""
    rows = []
    for m in missions:
        row: dict[str, object] = {"mission": m}
        for i, o in enumerate(OBJECTIVES):
            ours = summaries.get((m, o))
            row[f"{o} ours [s]"] = f"{ours['solve_time_s']:.1f}" if ours else "infeasible"
            if with_paper and m in PAPER_TABLE3_MIN:
                row[f"{o} paper [min]"] = PAPER_TABLE3_MIN[m][i]
        rows.append(row)
    return pd.DataFrame(rows)


def evaluation_table(results: pd.DataFrame) -> pd.DataFrame:
    """The evaluation's results cut to :data:`EVALUATION_COLUMNS`, "no DP" for a gap
    without a DP reference."""
    df = results[list(EVALUATION_COLUMNS)]
    return df.astype({"gap_to_dp_pct": object}).fillna({"gap_to_dp_pct": "no DP"})


def _img(path: Path, root: Path, caption: str) -> str:
    return html.image(path.relative_to(root).as_posix(), caption)


def write_index(
    out: Path, *, grid: str, horizon_s: int | None, vehicle: pd.DataFrame,
    mission_stats: Mapping[str, Mapping[str, float]], fits: Mapping[str, Mapping[str, Any]],
    summaries: Summaries, failures: Mapping[tuple[str, str, str], str], found: list[Finding],
    evaluation: pd.DataFrame, machine: Mapping[str, Any], wall_s: float,
    fronts: Mapping[tuple[str, str, str], pd.DataFrame] | None = None,
) -> Path:  # fmt: skip
    """Write ``out/index.html``; returns its path.

    Args:
        out: the report's folder, holding the figures of every part.
        grid, horizon_s: the DP grid's name and the missions' cut (``None``: whole).
        vehicle: :func:`vehicle_table`.
        mission_stats: per mission, its figures (``exms_gym.demand.summarize``).
        fits: per objective, the polynomial fit (``maps/fits.json``).
        summaries: per (mission, result name), the DP summary; the result name is the
            objective, or ``<objective>_table`` for the raw-table costs.
        failures: per (mission, objective, costs), why the DP refused the problem.
        found: the findings (:func:`agents.reports.findings.findings`).
        evaluation: the evaluation's results (``evaluate/results.csv``).
        machine: :func:`dp_benchmark.results.machine_name`.
        wall_s: the time the whole report took.
        fronts: per (mission, term a, term b), its ``front.csv`` (``pareto/<mission>_<a>_<b>/``).
    """
    out = Path(out)
    missions = list(mission_stats)
    fit_rows = [{"objective": o, "degree": f["degree"], "RMSE % (ours)": f["rmse_pct"],
                 "RMSE % (paper)": f["paper_rmse_pct"]} for o, f in fits.items()]  # fmt: skip
    g = next(iter(summaries.values()))["grid"] if summaries else {}
    mach = machine_text(machine)
    body = [
        "<h1>exms — exergy management strategies, reproduced</h1>",
        f"<p>Grid <b>{html.escape(grid)}</b> ({html.escape(json.dumps(g))}); "
        + (f"missions cut to their first {horizon_s} s; " if horizon_s else "")
        + f"report built in {wall_s:.0f} s on {html.escape(mach)}.</p>",
        "<h2>1. The vehicle (Table 2 and every assumption)</h2>",
        html.table(vehicle),
        "<h2>2. The missions (Fig. 13)</h2>",
        html.table(pd.DataFrame([{"mission": m, **s} for m, s in mission_stats.items()])),
        *[_img(out / "missions" / f"fig13_{m}.png", out, f"Fig. 13 — {m}") for m in missions],
        "<h2>3. Component maps and operating lines (Figs. 2–5, 7–12, 26)</h2>",
        html.table(pd.DataFrame(fit_rows)),
        *[_img(p, out, p.stem) for p in sorted((out / "maps").glob("fig*.png"))],
        "<h2>4. Dynamic Programming results (Figs. 14–24)</h2>",
        html.table(dp_table(summaries)),
        _img(out / "dp" / "fig24_summary.png", out, "Fig. 24 — summary over the missions"),
    ]
    if failures:
        body.append(
            "<p><b>Problems the DP refused as infeasible</b> (the report shows the others):</p>"
        )
        body.append(html.table(pd.DataFrame(
            [{"mission": m, "objective": o, "costs": c, "error": e}
             for (m, o, c), e in failures.items()])))  # fmt: skip
    fig14 = out / "dp" / "munson" / "fig14_poly_vs_table.png"
    if fig14.is_file():
        tv = {c: summaries[("munson", k)]["p_gen_total_variation_kw"]
              for c, k in (("poly", "fuel"), ("table", "fuel_table"))}  # fmt: skip
        body.append(f"<p>Total variation of P_gen on munson: polynomial costs "
                    f"{tv['poly']:.0f} kW, raw tables {tv['table']:.0f} kW.</p>")  # fmt: skip
        body.append(_img(fig14, out, "Fig. 14"))
    for m in missions:
        for path in sorted((out / "dp" / m).glob("*.png")):
            if path != fig14:
                body.append(_img(path, out, f"{path.stem} — {m}"))
    body += [
        "<h2>5. The paper's findings against ours (§4, §5)</h2>",
        html.table(findings_table(found)) if found else "<p>No complete set of strategies.</p>",
        "<h2>6. Table 3 — computational time</h2>",
        f"<p>Ours: {html.escape(mach)}, grid {html.escape(grid)}. "
        "Paper: AMD EPYC 7713, 64 cores at 2 GHz, 512 GB, at ΔSOC 0.01 %, ΔT 1 °C, "
        "ΔP_batt 100 W.</p>",
        html.table(table3(missions, summaries, with_paper=horizon_s is None)),
        "<h2>7. Online strategies against the DP optimum</h2>",
        "<p>SOC-corrected objective of each policy and its gap to the DP optimum of the same "
        "objective on the same mission (DP on the same grid); the correction prices the final "
        "SOC deviation at the genset's best cost per unit of electrical energy along the "
        "objective's operating line (exms_gym/soc_correction.py). <i>infeasible_steps</i> "
        "counts the steps at which no command met every constraint (the environment then "
        "applied the least-violating one): a policy with such steps left the model's limits, "
        "which the DP never does, so its gap is not like for like.</p>",
        html.table(evaluation_table(evaluation)),
    ]  # fmt: skip
    if fronts:
        body += [
            "<h2>8. Pareto fronts between the objectives</h2>",
            "<p>Each point is the DP optimum of the weighted objective (1 − w)·a + w·b, each "
            "term divided by its rate at 100 kW and T0 on the fuel line (exms_gym/objectives.py); "
            "w = 0 and w = 1 are the named strategies. Weighted sums find only the convex part "
            "of a front: a non-convex stretch holds no optimum of any weighting.</p>",
        ]
        for (m, a, b), df in fronts.items():
            cols = ["w_second", "fuel_kg", "exergy_destruction_mj", "heat_exergy_mj",
                    "soc_final", "t_gen_max_c", "error"]  # fmt: skip
            body.append(f"<h3>{html.escape(m)}: {html.escape(a)} – {html.escape(b)}</h3>")
            shown = df[cols].rename(columns={"w_second": f"w ({b})", "error": "DP"})
            shown["DP"] = [e if isinstance(e, str) and e else "solved" for e in shown["DP"]]
            body.append(html.table(shown.astype(object).where(shown.notna(), "—")))
            body.append(
                _img(out / "pareto" / f"{m}_{a}_{b}" / "front.png", out, f"front {a}–{b}, {m}")
            )
    return html.write_page(out / "index.html", "exms report", body)
