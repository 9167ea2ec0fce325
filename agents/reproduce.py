"""``exms reproduce``: the paper, reproduced and extended, in one report.

Parts, each written as soon as it finishes and skipped on a rerun when its stamp (the
vehicle config's hash, model code version, package version, grid, horizon) is unchanged:

1. ``maps/``      component maps, operating lines and fits (Figs. 2–5, 7–12, 26);
2. ``missions/``  the three Munson missions (Fig. 13);
3. ``dp/<mission>/<objective>/``  the three strategies by DP on each mission, with the
   comparison figures (Figs. 15–24) and, on ``munson``, the table-costs EMS (Fig. 14);
4. ``pareto/<mission>_<a>_<b>/``  the fuel–heat-exergy and fuel–destruction fronts by
   weighted sums (:mod:`agents.pareto`);
5. ``evaluate/``  the online policies against the DP optimum, where available;
6. ``findings.json``  the paper's findings against ours, one row per (profile, mission,
   finding) (:mod:`agents.reports.findings`);
7. ``index.html`` ties them together, the findings first (:mod:`agents.reports.paper`),
   and shows each profile's sensitivity study kept in the repository
   (:mod:`agents.reports.kept_study`; the study is too long to run here).

Parts 1–3 and the findings run once per vehicle profile: the first profile's in ``out``,
each other's in ``out/profiles/<name>/``; the fronts and the evaluation are the first
profile's.

This module decides what to run and what is up to date; the solves are
:mod:`agents.dp_runs`, the pages and figures :mod:`agents.reports`.

The output folder is its own: a rerun resumes into it (``reproduce.json`` marks it); a
folder holding anything else is refused, and ``overwrite`` starts over (the folder is
emptied first). The grid, the horizon, the missions and the profiles are checked before
any part runs.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from contextlib import nullcontext
from pathlib import Path
from typing import Any

import pandas as pd

from agents.reports.findings import MUNSON
from agents.stamps import done, mark
from agents.stamps import stamp as make_stamp
from exms_gym import __version__
from exms_gym.objectives import OBJECTIVES

#: the fronts of the report, and the weightings on each (the two ends are the named
#: strategies, solved already)
FRONT_PAIRS = (("fuel", "heat_exergy"), ("fuel", "exergy_destruction"))
FRONT_POINTS = 5
#: the vehicle profiles of the report when none is named: the physical reading first (it
#: also gets the fronts and the online policies), then the paper's literal one
PROFILES = ("m_atv", "m_atv-paper", "m_atv-seiliger")
DEFAULT_PROFILE = PROFILES[0]

__all__ = [
    "DEFAULT_PROFILE",
    "PROFILES",
    "FRONT_PAIRS",
    "FRONT_POINTS",
    "load_profile",
    "reproduce",
]


def load_profile(name: str) -> tuple[Any, dict[str, str]]:
    """The vehicle configuration of the profile ``name`` (a shipped profile or a vehicle
    file, :func:`exms_gym.profiles.load_vehicle`) and the source of each of its
    parameters (``{section.name: source}``).

    Raises:
        InputError: ``name`` is not a profile that can be loaded (argument ``profiles``).
    """
    from agents.inputs import checked_vehicle

    v = checked_vehicle(name, argument="profiles")
    return v.cfg, v.sources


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
    overwrite: bool = False,
    profiles: Sequence[str] = PROFILES,
    workers: int | None = None,
) -> Path:
    """Run every part into ``out``, write ``out/findings.json`` and ``out/index.html``;
    return the page's path.

    Args:
        profiles: the vehicle profiles (:func:`load_profile`), each given the maps, the
            missions, the DP and the findings; the first also the fronts and the
            evaluation, and its parts are in ``out`` (the others' in
            ``out/profiles/<name>/``).
        workers: the evaluation's runs at once, as Ray tasks (1: one after another in this
            process); default: this machine's cores where Ray is installed, else 1.

    Raises:
        InputError: a bad grid, horizon, mission, profile or ``workers``, or ``out`` a file, not
            writable, or holding something other than an earlier reproduction (unless
            ``overwrite``).
    """
    from agents.reports.findings import evaluable, write_findings
    from agents.reports.kept_study import KEPT_STUDIES, KeptStudy
    from agents.reports.paper import write_index
    from dp_benchmark.results import machine_name
    from exms_gym.maps import model_version

    profiles = tuple(profiles)
    out = _own_folder(Path(out), grid, horizon_s, missions, overwrite, profiles, workers)
    t_all = time.perf_counter()
    results, rows = [], []
    for i, name in enumerate(profiles):
        folder, say = (out, log) if i == 0 else (out / "profiles" / name, _prefixed(log, name))
        result, found = _profile_parts(folder, name, grid, horizon_s, missions, progress, say)
        results.append(result)
        rows += found
    cfg = load_profile(profiles[0])[0]
    mission_files = {m: out / "missions" / f"{m}.csv" for m in missions}
    fronts = _fronts(out, profiles[0], cfg, grid, missions, mission_files, horizon_s,
                     results[0].summaries, log)  # fmt: skip
    evaluation = _evaluate(out, profiles[0], cfg, grid, missions, mission_files, horizon_s,
                           retrain, log, _workers() if workers is None else workers)  # fmt: skip
    write_findings(out / "findings.json", rows)
    studies = [KeptStudy(p, KEPT_STUDIES / Path(p).name, load_profile(p)[0].digest(),
                         model_version()) for p in profiles]  # fmt: skip
    page = write_index(out, grid=grid, horizon_s=horizon_s, profiles=results, found=rows,
                       evaluation=evaluation, machine=machine_name(),
                       wall_s=time.perf_counter() - t_all, fronts=fronts,
                       studies=studies)  # fmt: skip
    met = sum(r["verdict"] for r in rows)
    lost = sum(not evaluable(r) for r in rows)
    unmet = f", {lost} not evaluable" if lost else ""
    log(f"findings: {met} of {len(rows)} met{unmet} ({out / 'findings.json'})")
    log(f"report: {page} ({time.perf_counter() - t_all:.0f} s in all)")
    return page


def _prefixed(log: Callable[[str], None], name: str) -> Callable[[str], None]:
    return lambda text: log(f"[{name}] {text}")


def _profile_parts(
    folder: Path, name: str, grid: str, horizon_s: int | None, missions: tuple[str, ...],
    progress: bool, log: Callable[[str], None],
) -> tuple[Any, list[dict[str, Any]]]:  # fmt: skip
    """The maps, the missions, the DP and the findings of the profile ``name`` in
    ``folder``: its :class:`~agents.reports.paper.ProfileResults` and findings rows."""
    from agents.dp_runs import solve_mission
    from agents.reports.dp import bars, comparison_figures, power_split
    from agents.reports.findings import findings, findings_rows, map_findings
    from agents.reports.maps import write_maps
    from agents.reports.paper import ProfileResults, vehicle_table
    from agents.reports.totals import poly_totals
    from dp_benchmark.solver import InfeasibleProblemError
    from exms_gym.maps import load_maps

    cfg, sources = load_profile(name)
    say = log
    stamp = make_stamp(cfg.digest(), part="maps")
    if done(folder / "maps", stamp, "fits.json"):
        say("maps: up to date, skipped")
    else:
        t = time.perf_counter()
        write_maps(folder / "maps", cfg)
        mark(folder / "maps", stamp)
        say(f"maps: written in {time.perf_counter() - t:.1f} s")
    maps = load_maps(cfg)

    mission_files, mission_stats = {}, {}
    for m in missions:
        mission_files[m] = _mission_csv(m, horizon_s, folder / "missions")
        mission_stats[m] = _mission_figure(mission_files[m], m, folder / "missions", cfg)
    say(f"missions: {', '.join(missions)}" + (f" (first {horizon_s} s)" if horizon_s else ""))

    failures: dict[tuple[str, str, str], str] = {}
    summaries: dict[tuple[str, str], dict] = {}
    trajs: dict[tuple[str, str], pd.DataFrame] = {}
    runs = [(m, obj, "poly") for m in missions for obj in OBJECTIVES]
    # raw-table costs: the EMS on munson for Fig. 14, and EMS against ExMS 1 without the
    # polynomial fit on the two missions where both are feasible
    runs += [(m, obj, "table") for m in ("munson", "munson-slope") if m in missions
             for obj in ("fuel", "exergy_destruction")]  # fmt: skip
    for m, obj, costs in runs:
        key = obj if costs == "poly" else f"{obj}_table"  # also the folder's name
        sub = folder / "dp" / m / key
        stamp = make_stamp(cfg.digest(), part="dp", mission=m, objective=obj,
                           costs=costs, grid=grid, horizon=horizon_s)  # fmt: skip
        if done(sub, stamp, "summary.json", "trajectory.csv"):
            summ = json.loads((sub / "summary.json").read_text())
            say(f"dp {m} {obj} ({costs}): up to date, skipped")
        else:
            try:
                summ = solve_mission(sub, cycle=str(mission_files[m]), objective=obj, grid=grid,
                                     costs=costs, progress=progress, overwrite=True,
                                     vehicle=name)  # fmt: skip
            except InfeasibleProblemError as err:
                failures[(m, obj, costs)] = str(err)
                say(f"dp {m} {obj} ({costs}): refused, {err}")
                continue
            mark(sub, stamp)
            say(f"dp {m} {obj} ({costs}): {summ['objective_value']:.4g} "
                f"{summ['objective_unit']} in {summ['solve_time_s']:.1f} s")  # fmt: skip
        trajs[(m, key)] = pd.read_csv(sub / "trajectory.csv")
        if costs == "poly":
            summ = {**summ, "poly": poly_totals(trajs[(m, key)], maps, obj)}
        summaries[(m, key)] = summ

    for m in missions:
        tr = {obj: trajs[(m, obj)] for obj in OBJECTIVES if (m, obj) in trajs}
        if tr:
            comparison_figures(tr, m, folder / "dp" / m)
    bars([s for (_, o), s in summaries.items() if o in OBJECTIVES],
         folder / "dp" / "fig24_summary.png")  # fmt: skip
    if ("munson", "fuel_table") in trajs:
        power_split(
            {"poly": trajs[("munson", "fuel")], "table": trajs[("munson", "fuel_table")]},
            "Fig. 14 — EMS with and without the polynomial fit (munson)",
            folder / "dp" / "munson" / "fig14_poly_vs_table.png",
        )
    found = map_findings(maps) + findings(summaries, trajs, failures)
    rows = findings_rows(found, profile=name, config_digest=cfg.digest(), grid=grid,
                         horizon_s=horizon_s)  # fmt: skip
    result = ProfileResults(
        name=name, folder=folder, vehicle=vehicle_table(cfg.model_dump(), sources),
        mission_stats=mission_stats, fits=json.loads((folder / "maps" / "fits.json").read_text()),
        summaries=summaries, failures=failures,
    )  # fmt: skip
    return result, rows


_MARK = "reproduce.json"


def _own_folder(out: Path, grid: str, horizon_s, missions, overwrite: bool,
                profiles: tuple[str, ...], workers: int | None) -> Path:  # fmt: skip
    """Check the inputs and the folder before any part runs; mark the folder as ours."""
    from agents.inputs import InputError, check_out_dir, check_workers, checked, resume_dir
    from dp_benchmark.grid import load_grid
    from exms_gym.missions import list_missions

    if horizon_s is not None and (
        isinstance(horizon_s, bool) or not isinstance(horizon_s, int) or horizon_s < 1
    ):
        raise InputError("horizon_s", f"the horizon must be a whole number of seconds >= 1, "
                         f"got {horizon_s!r}")  # fmt: skip
    check_workers(workers)
    with checked("grid"):
        load_grid(grid)
    unknown = [m for m in missions if m not in list_missions()]
    if unknown:
        raise InputError("missions", f"unknown missions {unknown}")
    if not profiles or len(set(profiles)) != len(profiles):
        raise InputError("profiles", f"give one or more distinct profiles, got {list(profiles)}")
    for name in profiles:
        load_profile(name)
    check_out_dir(out, overwrite=True)
    ours = (out / _MARK).is_file() or (out / "maps" / "stamp.json").is_file()
    resume_dir(
        out,
        ours=ours,
        overwrite=overwrite,
        holds="is not empty and holds no earlier reproduction to resume",
    )
    (out / _MARK).write_text(json.dumps({"version": __version__}))
    return out


def _fronts(out, vehicle, cfg, grid, missions, mission_files, horizon_s, summaries,
            log) -> dict:  # fmt: skip
    """The fuel–heat-exergy and fuel–destruction fronts of every mission, each a part of
    its own (skipped when up to date); the named strategies' points come from the
    summaries solved above."""
    from agents.pareto import pareto_front

    fronts = {}
    for name in missions:
        named = {o: summaries[(name, o)] for o in OBJECTIVES if (name, o) in summaries}
        for pair in FRONT_PAIRS:
            folder = out / "pareto" / f"{name}_{pair[0]}_{pair[1]}"
            stamp = make_stamp(cfg.digest(), part="pareto", mission=name, pair=pair,
                               points=FRONT_POINTS, grid=grid, horizon=horizon_s)  # fmt: skip
            if done(folder, stamp):
                log(f"pareto {name} {pair[0]}-{pair[1]}: up to date, skipped")
            else:
                t = time.perf_counter()
                pareto_front(folder, cycle=str(mission_files[name]), pair=pair,
                             points=FRONT_POINTS, grid=grid, named=named, overwrite=True,
                             resume=True, log=lambda _: None, vehicle=vehicle)  # fmt: skip
                mark(folder, stamp)
                log(f"pareto {name} {pair[0]}-{pair[1]}: {time.perf_counter() - t:.0f} s")
            fronts[(name, *pair)] = pd.read_csv(folder / "front.csv")
    return fronts


def _mission_figure(csv: Path, name: str, folder: Path, cfg: Any) -> dict[str, float]:
    from agents.reports.missions import mission_figure
    from exms_gym.demand import summarize
    from exms_gym.missions import load_mission

    m = load_mission(csv)
    mission_figure(m, cfg, folder / f"fig13_{name}.png")
    stats = summarize(m, cfg)
    return {k: v for k, v in stats.items() if k != "name" and v is not None}


def _workers() -> int:
    """The evaluation's runs at once: this machine's cores where Ray is installed, else 1."""
    import importlib.util
    import os

    return (os.cpu_count() or 1) if importlib.util.find_spec("ray") is not None else 1


def _evaluate(out, vehicle, cfg, grid, missions, mission_files, horizon_s, retrain,
              log, workers: int) -> pd.DataFrame:  # fmt: skip
    """The online policies on every mission and objective against the DP optimum,
    ``workers`` runs at once (as Ray tasks when more than one).

    With ``retrain`` the PPO and SAC policies are trained anew (into ``policies/``) with the
    shipped hyperparameters and evaluated in place of the shipped ones."""
    from agents.evaluate import BUILTIN_POLICIES, evaluate
    from agents.ray_runtime import ray_session
    from agents.reports.leaderboard import leaderboard

    folder = out / "evaluate"
    stamp = make_stamp(cfg.digest(), part="evaluate", grid=grid, horizon=horizon_s,
                       missions=missions, retrain=retrain)  # fmt: skip
    if done(folder, stamp, "results.csv"):
        log("evaluate: up to date, skipped")
        return pd.read_csv(folder / "results.csv")
    policies = list(BUILTIN_POLICIES)
    t = time.perf_counter()
    if retrain:
        from agents.train import train

        for algo in ("ppo", "sac"):
            for obj in OBJECTIVES:
                target = out / "policies" / f"{algo}-{obj}"
                log(f"train {algo} {obj} into {target}")
                resume = (target / "model.zip").is_file()  # else: start over
                train(
                    algo, obj, target, seed=0, resume=resume, overwrite=not resume, vehicle=vehicle
                )
        policies = [p for p in policies if p not in ("ppo", "sac")]
    rows = []
    with ray_session(None, workers) if workers > 1 else nullcontext():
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
                    overwrite=True,  # what an earlier try of other inputs left goes;
                    resume=True,  # the runs of an interrupted one of the same are kept
                    workers=workers,
                    vehicle=vehicle,
                )  # fmt: skip
            )
    df = pd.concat(rows, ignore_index=True)
    df.to_csv(folder / "results.csv", index=False)
    leaderboard(df).to_csv(folder / "leaderboard.csv", index=False)
    mark(folder, stamp)
    log(f"evaluate: {len(df)} runs in {time.perf_counter() - t:.0f} s")
    return df
