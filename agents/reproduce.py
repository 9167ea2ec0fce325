"""``exms reproduce``: the paper, reproduced and extended, in one report.

Parts, each written as soon as it finishes and skipped on a rerun when its stamp (vehicle
config hash, model code version, package version, grid, horizon) is unchanged:

1. ``maps/``      component maps, operating lines and fits (Figs. 2–5, 7–12, 26);
2. ``missions/``  the three Munson missions (Fig. 13);
3. ``dp/<mission>/<objective>/``  the three strategies by DP on each mission, with the
   comparison figures (Figs. 15–24) and, on ``munson``, the table-costs EMS (Fig. 14);
4. ``evaluate/``  the online policies against the DP optimum, where available;
5. ``index.html`` ties them together with the findings and Table 3.
"""

from __future__ import annotations

import hashlib
import html
import json
import time
from collections.abc import Callable
from pathlib import Path

import pandas as pd

from agents.findings import MUNSON, findings, findings_table
from exms_gym import __version__

OBJECTIVES = ("fuel", "exergy_destruction", "heat_exergy")
#: the paper's Table 3, in minutes, on a 64-core AMD EPYC 7713 with 512 GB
PAPER_TABLE3_MIN = {
    "munson": (416, 412, 417),
    "munson-slope": (392, 391, 390),
    "munson-slope-aux40": (382, 383, 387),
}


def _stamp(**parts: object) -> str:
    from exms_gym.config import load_vehicle_config
    from exms_gym.maps import model_version

    dp_code = hashlib.sha256()
    for f in sorted((Path(__file__).resolve().parents[1] / "dp_benchmark").glob("*.py")):
        dp_code.update(f.read_bytes())
    parts = {"cfg": load_vehicle_config().digest(), "model": model_version(),
             "dp": dp_code.hexdigest()[:12],
             "version": __version__, **parts}  # fmt: skip
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _done(folder: Path, stamp: str) -> bool:
    f = folder / "stamp.json"
    return f.is_file() and json.loads(f.read_text()).get("stamp") == stamp


def _mark(folder: Path, stamp: str) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "stamp.json").write_text(json.dumps({"stamp": stamp}))


def _mission_csv(name: str, horizon_s: int | None, folder: Path) -> Path:
    """The mission as a CSV (time_s, speed_mps, grade, aux_power_w), cut to the horizon."""
    from exms_gym.missions import load_mission

    m = load_mission(name)
    n = m.n_steps + 1 if horizon_s is None else min(m.n_steps + 1, int(horizon_s) + 1)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.csv"
    pd.DataFrame(
        {"time_s": m.time_s[:n], "speed_mps": m.speed_mps[:n], "grade": m.grade[:n],
         "aux_power_w": m.aux_power_w[:n]}
    ).to_csv(path, index=False)  # fmt: skip
    return path


def reproduce(
    out: Path | str,
    grid: str = "quick",
    retrain: bool = False,
    horizon_s: int | None = None,
    missions: tuple[str, ...] = MUNSON,
    progress: bool = True,
    log: Callable[[str], None] = print,
) -> Path:
    """Run every part into ``out`` and write ``out/index.html``; return its path."""
    from agents.cli.dp_cmd import run_solve
    from agents.maps_report import write_maps
    from dp_benchmark import figures
    from dp_benchmark.diagnostics import InfeasibleProblemError
    from dp_benchmark.results import machine_name

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t_all = time.perf_counter()

    stamp = _stamp(part="maps")
    if _done(out / "maps", stamp):
        log("maps: up to date, skipped")
    else:
        t = time.perf_counter()
        write_maps(out / "maps")
        _mark(out / "maps", stamp)
        log(f"maps: written in {time.perf_counter() - t:.1f} s")

    mission_files = {}
    mission_stats = {}
    for name in missions:
        mission_files[name] = _mission_csv(name, horizon_s, out / "missions")
        mission_stats[name] = _mission_figure(mission_files[name], name, out / "missions")
    log(f"missions: {', '.join(missions)}" + (f" (first {horizon_s} s)" if horizon_s else ""))

    failures: dict[tuple[str, str, str], str] = {}
    summaries: dict[tuple[str, str], dict] = {}
    trajs: dict[tuple[str, str], pd.DataFrame] = {}
    runs = [(name, obj, "poly") for name in missions for obj in OBJECTIVES]
    # raw-table costs: the EMS on munson for Fig. 14, and EMS against ExMS 1 without the
    # polynomial fit on the two missions where both are feasible
    runs += [(name, obj, "table") for name in ("munson", "munson-slope") if name in missions
             for obj in ("fuel", "exergy_destruction")]  # fmt: skip
    for name, obj, costs in runs:
        key = obj if costs == "poly" else f"{obj}_table"  # also the folder's name
        folder = out / "dp" / name / key
        stamp = _stamp(part="dp", mission=name, objective=obj, costs=costs, grid=grid,
                       horizon=horizon_s)  # fmt: skip
        if _done(folder, stamp):
            summ = json.loads((folder / "summary.json").read_text())
            log(f"dp {name} {obj} ({costs}): up to date, skipped")
        else:
            try:
                summ = run_solve(None, str(mission_files[name]), None, obj, grid, costs,
                                 folder, progress)  # fmt: skip
            except InfeasibleProblemError as err:
                failures[(name, obj, costs)] = str(err)
                log(f"dp {name} {obj} ({costs}): refused, {err}")
                continue
            _mark(folder, stamp)
            log(f"dp {name} {obj} ({costs}): {summ['objective_value']:.4g} "
                f"{summ['objective_unit']} in {summ['solve_time_s']:.1f} s")  # fmt: skip
        summaries[(name, key)] = summ
        trajs[(name, key)] = pd.read_csv(folder / "trajectory.csv")

    for name in missions:
        tr = {obj: trajs[(name, obj)] for obj in OBJECTIVES if (name, obj) in trajs}
        figures.comparison_figures(tr, name, out / "dp" / name)
    figures.bars([s for (n, o), s in summaries.items() if o in OBJECTIVES],
                 out / "dp" / "fig24_summary.png")  # fmt: skip
    if ("munson", "fuel_table") in trajs:
        figures.power_split(
            {"poly": trajs[("munson", "fuel")], "table": trajs[("munson", "fuel_table")]},
            "Fig. 14 — EMS with and without the polynomial fit (munson)",
            out / "dp" / "munson" / "fig14_poly_vs_table.png",
        )

    evaluation = _evaluate(out, grid, missions, mission_files, horizon_s, retrain, log)
    evaluation = evaluation[["mission", "objective", "policy", "objective_value_soc_corrected",
                             "gap_to_dp_pct", "infeasible_steps", "soc_final", "fuel_kg",
                             "wall_time_s"]]  # fmt: skip
    evaluation = evaluation.astype({"gap_to_dp_pct": object}).fillna({"gap_to_dp_pct": "no DP"})
    found = findings(summaries, trajs)
    page = _index_html(out, grid, horizon_s, mission_stats, summaries, found, evaluation,
                       failures, machine_name(), time.perf_counter() - t_all)  # fmt: skip
    log(f"report: {page} ({time.perf_counter() - t_all:.0f} s in all)")
    return page


def _mission_figure(csv: Path, name: str, folder: Path) -> dict[str, float]:
    from agents.cli.missions_cmd import _plot
    from exms_gym.config import load_vehicle_config
    from exms_gym.demand import summarize
    from exms_gym.missions import load_mission

    cfg = load_vehicle_config()
    m = load_mission(csv)
    _plot(m, cfg, folder / f"fig13_{name}.png")
    stats = summarize(m, cfg)
    return {k: v for k, v in stats.items() if k != "name" and v is not None}


ONLINE_POLICIES = ("dp", "thermostat", "power_follower", "ecms", "aecms", "ppo", "sac")


def _evaluate(out, grid, missions, mission_files, horizon_s, retrain, log) -> pd.DataFrame:
    """The online policies on every mission and objective against the DP optimum.

    With ``retrain`` the PPO and SAC policies are trained anew (into ``policies/``) with the
    shipped hyperparameters and evaluated in place of the shipped ones."""
    from agents.evaluate import evaluate

    folder = out / "evaluate"
    stamp = _stamp(part="evaluate", grid=grid, horizon=horizon_s, missions=missions,
                   retrain=retrain)  # fmt: skip
    if _done(folder, stamp):
        log("evaluate: up to date, skipped")
        return pd.read_csv(folder / "results.csv")
    policies = list(ONLINE_POLICIES)
    t = time.perf_counter()
    if retrain:
        from agents.train import train

        for algo in ("ppo", "sac"):
            for obj in OBJECTIVES:
                target = out / "policies" / f"{algo}-{obj}"
                log(f"train {algo} {obj} into {target}")
                train(algo, obj, target, seed=0, resume=(target / "model.zip").is_file())
        policies = [p for p in policies if p not in ("ppo", "sac")]
    rows = []
    for obj in OBJECTIVES:
        chosen = policies + (
            [str(out / "policies" / f"{a}-{obj}") for a in ("ppo", "sac")] if retrain else []
        )
        rows.append(
            evaluate(
                chosen,
                [str(mission_files[m]) for m in missions],
                [obj],
                folder / obj,
                grid=grid,
                progress=False,
            )  # fmt: skip
        )
    df = pd.concat(rows, ignore_index=True)
    df.to_csv(folder / "results.csv", index=False)
    _mark(folder, stamp)
    log(f"evaluate: {len(df)} runs in {time.perf_counter() - t:.0f} s")
    return df


def _number(v: float) -> str:
    """Four significant digits, without an exponent for ordinary magnitudes."""
    if v != 0 and not 1e-3 <= abs(v) < 1e7:
        return f"{v:.4g}"
    return f"{v:,.0f}" if abs(v) >= 1e4 else f"{v:.4g}"


def _table(df: pd.DataFrame) -> str:
    return df.to_html(index=False, border=0, classes="t", float_format=_number)


def _img(path: Path, root: Path, caption: str) -> str:
    rel = path.relative_to(root).as_posix()
    return (f'<figure><img src="{html.escape(rel)}" alt="{html.escape(caption)}">'
            f"<figcaption>{html.escape(caption)}</figcaption></figure>")  # fmt: skip


def _index_html(out, grid, horizon_s, mission_stats, summaries, found, evaluation, failures,
                machine, wall_s) -> Path:  # fmt: skip
    from exms_gym.config import load_vehicle_config_with_sources

    cfg, sources = load_vehicle_config_with_sources()
    values = cfg.model_dump()
    vehicle_rows = [
        {"parameter": key, "value": values[key.split(".")[0]][key.split(".")[1]], "source": src}
        for key, src in sources.items()
    ]
    missions = list(mission_stats)
    fits = json.loads((out / "maps" / "fits.json").read_text())
    fit_rows = [{"objective": o, "degree": f["degree"], "RMSE % (ours)": f["rmse_pct"],
                 "RMSE % (paper)": f["paper_rmse_pct"]} for o, f in fits.items()]  # fmt: skip
    dp_rows = [
        {"mission": m, "objective": s["objective"], "costs": s["costs"],
         "fuel [kg]": s["fuel_kg"], "|X_dest,genset| [MJ]": s["exergy_destruction_mj"],
         "|X_heat,genset| [MJ]": s["heat_exergy_mj"], "SOC final": s["soc_final"],
         "T_gen max [°C]": s["t_gen_max_c"]}
        for (m, o), s in sorted(summaries.items(), key=lambda kv: kv[0][1] not in OBJECTIVES)
    ]  # fmt: skip
    t3_rows = []
    for m in missions:
        row = {"mission": m}
        for i, o in enumerate(OBJECTIVES):
            ours = summaries.get((m, o))
            row[f"{o} ours [s]"] = f"{ours['solve_time_s']:.1f}" if ours else "infeasible"
            if m in PAPER_TABLE3_MIN and horizon_s is None:
                row[f"{o} paper [min]"] = PAPER_TABLE3_MIN[m][i]
        t3_rows.append(row)
    g = next(iter(summaries.values()))["grid"]
    body = [
        "<h1>exms — exergy management strategies, reproduced</h1>",
        f"<p>Grid <b>{html.escape(grid)}</b> ({html.escape(json.dumps(g))}); "
        + (f"missions cut to their first {horizon_s} s; " if horizon_s else "")
        + f"report built in {wall_s:.0f} s on {html.escape(machine['cpu'])}, "
        f"{machine['cores']} cores, {machine['memory_gb']:.0f} GB.</p>",
        "<h2>1. The vehicle (Table 2 and every assumption)</h2>",
        _table(pd.DataFrame(vehicle_rows)),
        "<h2>2. The missions (Fig. 13)</h2>",
        _table(pd.DataFrame([{"mission": m, **s} for m, s in mission_stats.items()])),
        *[_img(out / "missions" / f"fig13_{m}.png", out, f"Fig. 13 — {m}") for m in missions],
        "<h2>3. Component maps and operating lines (Figs. 2–5, 7–12, 26)</h2>",
        _table(pd.DataFrame(fit_rows)),
        *[_img(p, out, p.stem) for p in sorted((out / "maps").glob("fig*.png"))],
        "<h2>4. Dynamic Programming results (Figs. 14–24)</h2>",
        _table(pd.DataFrame(dp_rows)),
        _img(out / "dp" / "fig24_summary.png", out, "Fig. 24 — summary over the missions"),
    ]
    if failures:
        body.append(
            "<p><b>Problems the DP refused as infeasible</b> (the report shows the others):</p>"
        )
        body.append(_table(pd.DataFrame(
            [{"mission": m, "objective": o, "costs": c, "error": e}
             for (m, o, c), e in failures.items()])))  # fmt: skip
    if (out / "dp" / "munson" / "fig14_poly_vs_table.png").is_file():
        tv = {c: summaries[("munson", k)]["p_gen_total_variation_kw"]
              for c, k in (("poly", "fuel"), ("table", "fuel_table"))}  # fmt: skip
        body.append(f"<p>Total variation of P_gen on munson: polynomial costs "
                    f"{tv['poly']:.0f} kW, raw tables {tv['table']:.0f} kW.</p>")  # fmt: skip
        body.append(_img(out / "dp" / "munson" / "fig14_poly_vs_table.png", out, "Fig. 14"))
    for m in missions:
        for path in sorted((out / "dp" / m).glob("*.png")):
            if path.stem != "fig14_poly_vs_table":
                body.append(_img(path, out, f"{path.stem} — {m}"))
    body += [
        "<h2>5. The paper's findings against ours (§4, §5)</h2>",
        _table(findings_table(found)) if found else "<p>No complete set of strategies.</p>",
        "<h2>6. Table 3 — computational time</h2>",
        f"<p>Ours: {html.escape(machine['cpu'])}, {machine['cores']} cores, grid {html.escape(grid)}. "
        "Paper: AMD EPYC 7713, 64 cores at 2 GHz, 512 GB, at ΔSOC 0.01 %, ΔT 1 °C, "
        "ΔP_batt 100 W.</p>",
        _table(pd.DataFrame(t3_rows)),
        "<h2>7. Online strategies against the DP optimum</h2>",
        "<p>SOC-corrected objective of each policy and its gap to the DP optimum of the same "
        "objective on the same mission (DP on the same grid); the correction prices the final "
        "SOC deviation at the genset's best cost per unit of electrical energy along the "
        "objective's operating line (exms_gym/soc_correction.py). <i>infeasible_steps</i> "
        "counts the steps at which no command met every constraint (the environment then "
        "applied the least-violating one): a policy with such steps left the model's limits, "
        "which the DP never does, so its gap is not like for like.</p>",
        _table(evaluation),
    ]  # fmt: skip
    style = ("body{font-family:sans-serif;max-width:1100px;margin:auto;padding:1em}"
             "table.t{border-collapse:collapse;font-size:90%}table.t td,table.t th"
             "{border:1px solid #ccc;padding:2px 6px}figure{display:inline-block;margin:6px}"
             "img{max-width:520px}")  # fmt: skip
    page = out / "index.html"
    page.write_text(f"<!doctype html><html><head><meta charset='utf-8'><title>exms report"
                    f"</title><style>{style}</style></head><body>{''.join(body)}</body></html>")  # fmt: skip
    return page
