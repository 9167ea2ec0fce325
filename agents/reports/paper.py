"""``index.html`` of ``exms reproduce``: the paper reproduced, summary first.

The page opens with what a reviewer asks first — the paper's findings against ours
(:func:`agents.reports.findings.findings_table`, one column per vehicle profile), the
Fig. 24 analog and the Pareto fronts — then the parts in detail (missions, maps, DP,
Table 3, online policies, fronts) and, last, every parameter of the vehicle with its
source. It shows what it is given and the figures the parts wrote into the report's
folder (``missions/``, ``maps/``, ``dp/<mission>/``, ``pareto/``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from agents.reports import html
from agents.reports.dp import machine_text
from agents.reports.findings import evaluable, finding_details, findings_table
from agents.reports.kept_study import KeptStudy, kept_study_section
from agents.reports.leaderboard import RANKING_RULE, gap_color, leaderboard, leaderboard_html
from agents.reports.plotting import STRATEGY_LABEL
from agents.reports.totals import NOT_EVALUABLE
from exms_gym.demand import STAT_LABELS
from exms_gym.objectives import OBJECTIVES, report_unit

__all__ = [
    "EVALUATION_COLUMNS",
    "PAPER_TABLE3_MIN",
    "ProfileResults",
    "dp_table",
    "evaluation_table",
    "gap_matrices",
    "mission_table",
    "poly_table",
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
#: the columns of the evaluation's results shown on the page (``evaluate/results.csv``)
EVALUATION_COLUMNS = ("mission", "objective", "policy", "objective_value_soc_corrected",
                      "gap_to_dp_pct", "infeasible_steps", "soc_final", "fuel_kg",
                      "wall_time_s")  # fmt: skip
#: the short name of each strategy
SHORT = {"fuel": "EMS", "exergy_destruction": "ExMS 1", "heat_exergy": "ExMS 2"}

Summaries = Mapping[tuple[str, str], Mapping[str, Any]]


@dataclass(frozen=True)
class ProfileResults:
    """What the parts of one vehicle profile gave.

    Attributes:
        name: the profile's name.
        folder: where its parts wrote (the report's folder for the first profile).
        vehicle: :func:`vehicle_table`.
        mission_stats: per mission, its figures (``exms_gym.demand.summarize``).
        fits: per objective, the polynomial fit (``maps/fits.json``).
        summaries: per (mission, result name), the DP summary; the result name is the
            objective, or ``<objective>_table`` for the raw-table costs; a summary may hold
            ``"poly"``, its polynomial-evaluated totals.
        failures: per (mission, objective, costs), why the DP refused the problem.
    """

    name: str
    folder: Path
    vehicle: pd.DataFrame
    mission_stats: Mapping[str, Mapping[str, float]]
    fits: Mapping[str, Mapping[str, Any]]
    summaries: Summaries
    failures: Mapping[tuple[str, str, str], str] = field(default_factory=dict)


def _value_text(v: Any) -> str:
    if isinstance(v, tuple | list):
        return "[" + ", ".join(_value_text(x) for x in v) + "]"
    if isinstance(v, float):
        return html.number(v)
    return str(v)


def vehicle_table(values: Mapping[str, Any], sources: Mapping[str, str]) -> pd.DataFrame:
    """Every sourced parameter (``section.name``) of the vehicle with its value."""
    rows = []
    for key, src in sources.items():
        section, name = key.split(".")[:2]
        rows.append({"parameter": key, "value": _value_text(values[section][name]),
                     "source": src})  # fmt: skip
    return pd.DataFrame(rows)


#: the unit of a mission figure by the end of its key
_STAT_UNITS = (("_kmh", "km/h"), ("_km", "km"), ("_kw", "kW"), ("_mj", "MJ"), ("_s", "s"),
               ("_m", "m"), ("_c", "°C"))  # fmt: skip


def mission_table(stats: Mapping[str, Mapping[str, float]]) -> pd.DataFrame:
    """The missions' figures, one row per quantity (its unit in brackets), one column per
    mission, each number to its unit's precision."""
    keys = list(dict.fromkeys(k for s in stats.values() for k in s))
    rows = []
    for key in keys:
        unit = next((u for end, u in _STAT_UNITS if key.endswith(end)), None)
        name = key[: -len(next(e for e, u in _STAT_UNITS if u == unit))] if unit else key
        name = STAT_LABELS.get(key, name.replace("_", " "))
        row: dict[str, str] = {"quantity": f"{name} [{unit}]" if unit else name}
        for m, s in stats.items():
            row[m] = html.quantity(s.get(key), unit)
        rows.append(row)
    return pd.DataFrame(rows)


def dp_table(summaries: Summaries) -> pd.DataFrame:
    """One row per DP result, the polynomial-cost ones first (model-evaluated totals)."""
    order = sorted(summaries.items(), key=lambda kv: kv[0][1] not in OBJECTIVES)
    return pd.DataFrame(
        [{"mission": m, "strategy": SHORT.get(s["objective"], s["objective"]),
          "objective": s["objective"], "costs": s["costs"],
          "fuel [kg]": s["fuel_kg"], "|X_dest,genset| [MJ]": s["exergy_destruction_mj"],
          "|X_heat,genset| [MJ]": s["heat_exergy_mj"], "SOC final": s["soc_final"],
          "T_gen max [°C]": s["t_gen_max_c"]}
         for (m, _), s in order]
    )  # fmt: skip


def poly_table(summaries: Summaries) -> pd.DataFrame:
    """The polynomial-evaluated totals of every polynomial-cost result that has them."""
    return pd.DataFrame(
        [{"mission": m, "strategy": SHORT[o], "fuel [kg]": s["poly"]["fuel_kg"],
          "|X_dest,genset| [MJ]": s["poly"]["exergy_destruction_mj"],
          "|X_heat,genset| [MJ]": s["poly"]["heat_exergy_mj"]}
         for (m, o), s in summaries.items() if o in OBJECTIVES and "poly" in s]
    )  # fmt: skip


def table3(missions: list[str], summaries: Summaries, with_paper: bool) -> pd.DataFrame:
    """Solve times per mission and objective (ours in s; the paper's in min if asked and
    known for the mission)."""
    rows = []
    for m in missions:
        row: dict[str, object] = {"mission": m}
        for i, o in enumerate(OBJECTIVES):
            ours = summaries.get((m, o))
            row[f"{SHORT[o]} ours [s]"] = (
                html.quantity(ours["solve_time_s"], "s") if ours else "infeasible"
            )
            if with_paper and m in PAPER_TABLE3_MIN:
                row[f"{SHORT[o]} paper [min]"] = PAPER_TABLE3_MIN[m][i]
        rows.append(row)
    return pd.DataFrame(rows)


def evaluation_table(results: pd.DataFrame) -> pd.DataFrame:
    """The evaluation's results (:data:`EVALUATION_COLUMNS`), each number in its unit's
    precision, the objective with its unit, "no DP" for a gap without a DP reference."""
    rows = []
    for r in results[list(EVALUATION_COLUMNS)].itertuples(index=False):
        unit = report_unit(r.objective)[0]
        gap = r.gap_to_dp_pct
        rows.append({"mission": r.mission, "objective": r.objective, "policy": r.policy,
                     "SOC-corrected objective": html.quantity(r.objective_value_soc_corrected,
                                                              unit, with_unit=True),
                     "gap to DP [%]": "no DP" if pd.isna(gap) else html.quantity(gap, "%"),
                     "infeasible steps": str(int(r.infeasible_steps)),
                     "SOC final": html.quantity(r.soc_final, ""),
                     "fuel [kg]": html.quantity(r.fuel_kg, "kg"),
                     "wall time [s]": html.quantity(r.wall_time_s, "s")})  # fmt: skip
    return pd.DataFrame(rows)


def gap_matrices(results: pd.DataFrame) -> dict[str, tuple[list[str], list[list[html.Cell]]]]:
    """Per objective, the policies (rows, DP left out) × missions (columns) of the gaps to
    the DP, each cell coloured by :func:`gap_color`; a policy with infeasible steps says
    how many below its gap."""
    out = {}
    d = results[results["policy"] != "dp"]
    for obj in dict.fromkeys(d["objective"]):
        sub = d[d["objective"] == obj]
        missions = list(dict.fromkeys(sub["mission"]))
        rows = []
        for pol in dict.fromkeys(sub["policy"]):
            row: list[html.Cell] = [html.Cell(pol)]
            for m in missions:
                hit = sub[(sub["policy"] == pol) & (sub["mission"] == m)]
                if hit.empty:
                    row.append(html.Cell("—", background=gap_color(math.nan)))
                    continue
                gap, bad = float(hit["gap_to_dp_pct"].iloc[0]), int(hit["infeasible_steps"].iloc[0])
                text = "no DP" if math.isnan(gap) else html.quantity(gap, "%", signed=True) + " %"
                note = f"{bad} infeasible steps" if bad else ""
                row.append(html.Cell(text, note=note, cls="num", background=gap_color(gap)))
            rows.append(row)
        out[obj] = (["policy", *missions], rows)
    return out


def _grid_text(g: dict[str, Any]) -> str:
    """A grid's steps and sizes as a reader takes them in, from a DP summary's ``grid``."""
    if not g:
        return ""
    return (f" (ΔSOC {g['d_soc']:g}, ΔT_gen {g['d_temp_c']:g} °C, ΔP_batt "
            f"{g['d_p_batt_w'] / 1e3:g} kW: {g['n_soc']} × {g['n_temp']} states, "
            f"{g['n_control']} controls, {g['n_stages']} stages)")  # fmt: skip


def _duration(seconds: float) -> str:
    if seconds < 120:
        return html.quantity(seconds, "s", with_unit=True)
    return html.quantity(seconds / 60, "min", with_unit=True)


#: what a figure shows, by the end of its file name (``fig07_map_fuel`` → ``map_fuel``)
_SHOWS = {
    "r0_cell": "the cell's internal resistance R0 over SOC",
    "ocv_cell": "the cell's open-circuit voltage over SOC",
    "gen_efficiency": "the generator's efficiency over speed and torque",
    "gen_exergy_destruction": "the generator's exergy destruction over speed and torque",
    "map_fuel": "the genset's efficiency and the EMS operating line",
    "map_exergy_destruction": "the genset's exergy destruction and the ExMS 1 line",
    "map_heat_exergy": "the genset's heat exergy and the ExMS 2 line",
    "fit_fuel": "the fuel rate along the EMS line and its polynomial fit",
    "fit_exergy_destruction": "the exergy destruction along the ExMS 1 line and its fit",
    "fit_heat_exergy": "the heat exergy along the ExMS 2 line and its fit",
    "t_cyl": "the in-cylinder gas temperature over the engine's map",
    "power_split": "the power split of the three strategies",
    "states": "SOC and T_gen of the three strategies",
    "cumulative": "the fuel, exergy destruction and heat exergy summed over the mission",
}


def _caption(stem: str) -> str:
    """A figure's caption from its file name: ``fig02_r0_cell`` → ``Fig. 2 — the cell's
    internal resistance R0 over SOC`` (the name's words where :data:`_SHOWS` has none)."""
    head, _, rest = stem.partition("_")
    if head.startswith("fig") and head[3:].isdigit():
        return f"Fig. {int(head[3:])} — {_SHOWS.get(rest, rest.replace('_', ' '))}"
    return stem.replace("_", " ")


def _img(path: Path, root: Path, caption: str, *, wide: bool = False) -> str:
    return html.image(path.relative_to(root).as_posix(), caption, wide=wide)


def _findings_html(rows: Sequence[Mapping[str, Any]]) -> str:
    table = findings_table(rows)
    if table.empty:
        return "<p>No complete set of strategies.</p>"
    profiles = list(table.columns[6:])
    details = finding_details(rows)
    body, classes, last = [], [], None
    for r in table.to_dict("records"):
        first = r["finding"] != last
        last = r["finding"]
        cells: list[html.Cell | str] = [
            html.Cell(r["claim"], note=f"{r['finding']}: {r['metric']}")
            if first else html.Cell(r["claim"], cls="rep"),
            r["mission"],
            html.Cell(r["paper"], note=f"test: {r['test']}")
            if first else html.Cell(r["paper"], cls="rep"),
        ]  # fmt: skip
        for p in profiles:
            text = r[p]
            cls = "ok" if text.endswith("✓") else "no" if text.endswith("✗") else ""
            note = details.get((r["finding"], r["mission"], p), "")
            cells.append(html.Cell(text, note=note, cls=cls))
        body.append(cells)
        classes.append("group" if first else "")
    return html.cell_table(["finding", "mission", "paper", *profiles], body, classes)


def _summary(out: Path, found: Sequence[Mapping[str, Any]], fronts) -> list[str]:
    n = len(found)
    agree = sum(bool(r["verdict"]) for r in found)
    lost = sum(not evaluable(r) for r in found)
    unmet = f"; {lost} not evaluable, why in its note" if lost else ""
    parts = [
        "<h2>Summary: the paper's findings against ours</h2>",
        f"<p class='lead'>Each row is a claim of the paper made a test (the criterion under "
        f"the paper's statement) and our value on each vehicle profile: ✓ meets it, ✗ does "
        f"not ({agree} of {n} met{unmet}). Percentages are changes against the EMS on the same "
        "mission. <i>model-evaluated</i>: the totals of the simulated trajectory on the "
        "model's tables; <i>polynomial-evaluated</i>: the §3.5 fits along each strategy's "
        "line, the costs the DP minimized. The same rows are in <a href='findings.json'>"
        "findings.json</a>.</p>",
        _findings_html(found),
        _img(out / "dp" / "fig24_summary.png", out, "Fig. 24 analog — totals of the three "
             "strategies on the three missions (model-evaluated)", wide=True),
    ]  # fmt: skip
    if fronts:
        parts.append("<p>The Pareto fronts between fuel and each exergy term (weighted sums, "
                     "§6 below): the named strategies are their ends.</p>")  # fmt: skip
        parts += [_img(out / "pareto" / f"{m}_{a}_{b}" / "front.png", out,
                       f"front {a} – {b}, {m}") for (m, a, b) in fronts]  # fmt: skip
    return parts


def _dp_section(out: Path, pr: ProfileResults, missions: Sequence[str]) -> list[str]:
    body = [html.table(dp_table(pr.summaries), {"SOC final": ""})]
    poly = poly_table(pr.summaries)
    if not poly.empty:
        body += ["<p>The same results read by the polynomial fits along each strategy's line "
                 "(the strategy's own objective is the DP's optimal cost):</p>",
                 html.table(poly)]  # fmt: skip
        if poly.isna().any(axis=None):
            body.append(f"<p>—: not evaluable, {html.escape(NOT_EVALUABLE)}.</p>")
    if pr.failures:
        body.append("<p><b>Problems the DP refused as infeasible</b> (the report shows the "
                    "others):</p>")  # fmt: skip
        body.append(html.table(pd.DataFrame(
            [{"mission": m, "objective": o, "costs": c, "error": e}
             for (m, o, c), e in pr.failures.items()])))  # fmt: skip
    fig14 = out / "dp" / "munson" / "fig14_poly_vs_table.png"
    if fig14.is_file() and ("munson", "fuel_table") in pr.summaries:
        tv = {c: pr.summaries[("munson", k)]["p_gen_total_variation_kw"]
              for c, k in (("poly", "fuel"), ("table", "fuel_table"))}  # fmt: skip
        body.append(f"<p>Total variation of P_gen on munson: polynomial costs "
                    f"{html.quantity(tv['poly'], 'kW', with_unit=True)}, raw tables "
                    f"{html.quantity(tv['table'], 'kW', with_unit=True)}.</p>")  # fmt: skip
        body.append(_img(fig14, out, "Fig. 14 — EMS with and without the polynomial fit"))
    for m in missions:
        for path in sorted((out / "dp" / m).glob("*.png")):
            if path != fig14:
                body.append(_img(path, out, f"{_caption(path.stem)}, {m}"))
    return body


def write_index(
    out: Path, *, grid: str, horizon_s: int | None, profiles: Sequence[ProfileResults],
    found: Sequence[Mapping[str, Any]], evaluation: pd.DataFrame, machine: Mapping[str, Any],
    wall_s: float, fronts: Mapping[tuple[str, str, str], pd.DataFrame] | None = None,
    studies: Sequence[KeptStudy] = (),
) -> Path:  # fmt: skip
    """Write ``out/index.html``; returns its path.

    Args:
        out: the report's folder, holding the figures of every part.
        grid, horizon_s: the DP grid's name and the missions' cut (``None``: whole).
        profiles: each vehicle profile's results, the first one in ``out`` (shown in full;
            the others' DP tables only, their figures are in their folders).
        found: the rows of ``findings.json`` (:func:`agents.reports.findings.findings_rows`).
        evaluation: the evaluation's results (``evaluate/results.csv``), first profile.
        machine: :func:`dp_benchmark.results.machine_name`.
        wall_s: the time the whole report took.
        fronts: per (mission, term a, term b), its ``front.csv`` (first profile).
        studies: each profile's kept sensitivity study, a section each
            (:func:`agents.reports.kept_study.kept_study_section`, its charts in ``out``).
    """
    out = Path(out)
    first = profiles[0]
    missions = list(first.mission_stats)
    g = next(iter(first.summaries.values()))["grid"] if first.summaries else {}
    mach = machine_text(machine)
    fit_rows = [{"objective": o, "degree": f["degree"], "RMSE ours [%]": f["rmse_pct"],
                 "RMSE paper [%]": f["paper_rmse_pct"]} for o, f in first.fits.items()]  # fmt: skip
    body = [
        "<h1>exms — exergy management strategies, reproduced</h1>",
        f"<p class='lead'>Pozzato <i>et al.</i>, ASME JDSMC, DOI 10.1115/1.4063610. Vehicle "
        f"profiles: <b>{html.escape(', '.join(p.name for p in profiles))}</b>; DP grid "
        f"<b>{html.escape(grid)}</b>{html.escape(_grid_text(g))}; "
        + (f"missions cut to their first {horizon_s} s; " if horizon_s else "whole missions; ")
        + f"built in {_duration(wall_s)} on "
        f"{html.escape(mach)}.</p>",
        *_summary(out, found, fronts),
        "<h2>1. The missions (Fig. 13)</h2>",
        html.table(mission_table(first.mission_stats)),
        *[_img(out / "missions" / f"fig13_{m}.png", out,
               f"Fig. 13 — speed, grade and power of {m}") for m in missions],  # fmt: skip
        "<h2>2. Component maps and operating lines (Figs. 2–5, 7–12, 26)</h2>",
        html.table(pd.DataFrame(fit_rows)),
        *[_img(p, out, _caption(p.stem)) for p in sorted((out / "maps").glob("fig*.png"))],
        "<h2>3. Dynamic Programming results (Figs. 14–24)</h2>",
        *_dp_section(out, first, missions),
    ]  # fmt: skip
    for pr in profiles[1:]:
        rel = pr.folder.relative_to(out).as_posix()
        body += [f"<h3>Profile {html.escape(pr.name)}</h3>",
                 f"<p>Figures and tables in <a href='{html.escape(rel)}'>"
                 f"{html.escape(rel)}/</a>.</p>",
                 html.table(dp_table(pr.summaries), {"SOC final": ""})]  # fmt: skip
    body += [
        "<h2>4. Table 3 — computational time</h2>",
        f"<p>Ours: {html.escape(mach)}, grid {html.escape(grid)}. "
        "Paper: AMD EPYC 7713, 64 cores at 2 GHz, 512 GB, at ΔSOC 0.01 %, ΔT 1 °C, "
        "ΔP_batt 100 W.</p>",
        html.table(table3(missions, first.summaries, with_paper=horizon_s is None)),
        *_convergence(first.name),
        *_evaluation_section(evaluation),
    ]  # fmt: skip
    if fronts:
        body += _fronts_section(out, fronts)
    for study in studies:
        body += kept_study_section(study, out, grid=grid)
    body += [
        "<h2>7. The vehicle (Table 2 and every assumption)</h2>",
        f"<p>Profile {html.escape(first.name)}: every parameter with its source.</p>",
        html.table(first.vehicle),
    ]
    return html.write_page(out / "index.html", "exms report", body)


def _convergence(profile: str) -> list[str]:
    """The kept quick → reference → paper table, checked against this profile's model."""
    from agents.reports.convergence import convergence_section
    from exms_gym.maps import model_version
    from exms_gym.profiles import load_vehicle

    return convergence_section(load_vehicle(profile).digest, model_version())


def _evaluation_section(evaluation: pd.DataFrame) -> list[str]:
    body = [
        "<h2>5. Online strategies against the DP optimum</h2>",
        "<p>Gap of each policy's SOC-corrected objective to the DP optimum of the same "
        "objective on the same mission (DP on the same grid), one table per objective: green "
        "near the optimum, red far from it, blue below it. The correction prices the final "
        "SOC deviation at the genset's best cost per unit of electrical energy along the "
        "objective's operating line (exms_gym/soc_correction.py). A policy with "
        "<i>infeasible steps</i> left the model's limits at those steps (the environment "
        "applied the least-violating command), which the DP never does, so its gap is not "
        "like for like.</p>",
        "<h3>Leaderboard</h3>",
        f"<p>{html.escape(RANKING_RULE)}</p>",
        leaderboard_html(leaderboard(evaluation)),
    ]
    for obj, (columns, rows) in gap_matrices(evaluation).items():
        body.append(f"<h3>{html.escape(STRATEGY_LABEL.get(obj, obj))}: gap to the DP</h3>")
        body.append(html.cell_table(columns, rows))
    body += ["<h3>Every run</h3>", html.table(evaluation_table(evaluation))]
    return body


def _fronts_section(out: Path, fronts: Mapping[tuple[str, str, str], pd.DataFrame]) -> list[str]:
    body = [
        "<h2>6. Pareto fronts between the objectives</h2>",
        "<p>Each point is the DP optimum of the weighted objective (1 − w)·a + w·b, each "
        "term divided by its rate at 100 kW and T0 on the fuel line (exms_gym/objectives.py); "
        "w = 0 and w = 1 are the named strategies. Weighted sums find only the convex part "
        "of a front: a non-convex stretch holds no optimum of any weighting.</p>",
    ]
    names = {"fuel_kg": "fuel [kg]", "exergy_destruction_mj": "|X_dest,genset| [MJ]",
             "heat_exergy_mj": "|X_heat,genset| [MJ]", "soc_final": "SOC final",
             "t_gen_max_c": "T_gen max [°C]", "error": "DP"}  # fmt: skip
    for (m, a, b), df in fronts.items():
        body.append(f"<h3>{html.escape(m)}: {html.escape(a)} – {html.escape(b)}</h3>")
        shown = df[["w_second", *names]].rename(columns={"w_second": f"w ({b})", **names})
        shown["DP"] = [e if isinstance(e, str) and e else "solved" for e in shown["DP"]]
        body.append(html.table(shown, {"SOC final": ""}))
        body.append(_img(out / "pareto" / f"{m}_{a}_{b}" / "front.png", out,
                         f"front {a}–{b}, {m}"))  # fmt: skip
    return body
