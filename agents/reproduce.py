"""``exms reproduce``: the paper, reproduced and extended, in one report.

Parts, each written as soon as it finishes and skipped on a rerun when its stamp (vehicle
config hash, model code version, package version, grid, horizon) is unchanged:

1. ``maps/``      component maps, operating lines and fits (Figs. 2–5, 7–12, 26);
2. ``missions/``  the three Munson missions (Fig. 13);
3. ``dp/<mission>/<objective>/``  the three strategies by DP on each mission, with the
   comparison figures (Figs. 15–24) and, on ``munson``, the table-costs EMS (Fig. 14);
4. ``pareto/<mission>_<a>_<b>/``  the fuel–heat-exergy and fuel–destruction fronts by
   weighted sums (:mod:`agents.pareto`);
5. ``evaluate/``  the online policies against the DP optimum, where available;
6. ``index.html`` ties them together with the findings and Table 3
   (:mod:`agents.reports.paper`).

This module decides what to run and what is up to date; the solves are
:mod:`agents.dp_runs`, the pages and figures :mod:`agents.reports`.

The output folder is its own: a rerun resumes into it (``reproduce.json`` marks it); a
folder holding anything else is refused, and ``overwrite`` starts over (the folder is
emptied first). The grid and the horizon are checked before any part runs.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path

import pandas as pd

from agents.reports.findings import MUNSON, findings
from exms_gym import __version__
from exms_gym.cache import atomic_write, load_or_none
from exms_gym.digest import digest
from exms_gym.objectives import OBJECTIVES

#: the fronts of the report, and the weightings on each (the two ends are the named
#: strategies, solved already)
FRONT_PAIRS = (("fuel", "heat_exergy"), ("fuel", "exergy_destruction"))
FRONT_POINTS = 5

__all__ = ["reproduce"]


def _stamp(**parts: object) -> str:
    from dp_benchmark.source import source_digest
    from exms_gym.config import load_vehicle_config
    from exms_gym.maps import model_version

    return digest({"cfg": load_vehicle_config().digest(), "model": model_version(),
                   "dp": source_digest(), "version": __version__, **parts})  # fmt: skip


def _read_stamp(file: Path) -> str:
    return str(json.loads(file.read_text())["stamp"])


def _read_output(file: Path) -> object:
    return json.loads(file.read_text()) if file.suffix == ".json" else pd.read_csv(file)


def _done(folder: Path, stamp: str, *outputs: str) -> bool:
    """Whether the part in ``folder`` is stamped ``stamp`` and its ``outputs`` (JSON or CSV
    files) read back; a damaged stamp or output is one warning line and the part is redone."""
    if load_or_none(folder / "stamp.json", _read_stamp, "reproduce stamp") != stamp:
        return False
    return all(
        load_or_none(folder / name, _read_output, "reproduce output") is not None
        for name in outputs
    )


def _mark(folder: Path, stamp: str) -> None:
    atomic_write(folder / "stamp.json", lambda f: f.write_text(json.dumps({"stamp": stamp})))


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
) -> Path:
    """Run every part into ``out`` and write ``out/index.html``; return its path.

    Raises:
        InputError: a bad grid or horizon, or ``out`` a file, not writable, or holding
            something other than an earlier reproduction (unless ``overwrite``).
    """
    from agents.dp_runs import solve_mission
    from agents.reports.dp import bars, comparison_figures, power_split
    from agents.reports.maps import write_maps
    from agents.reports.paper import vehicle_table, write_index
    from dp_benchmark.results import machine_name
    from dp_benchmark.solver import InfeasibleProblemError
    from exms_gym.config import load_vehicle_config_with_sources

    out = _own_folder(Path(out), grid, horizon_s, missions, overwrite)
    t_all = time.perf_counter()

    stamp = _stamp(part="maps")
    if _done(out / "maps", stamp, "fits.json"):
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
        if _done(folder, stamp, "summary.json", "trajectory.csv"):
            summ = json.loads((folder / "summary.json").read_text())
            log(f"dp {name} {obj} ({costs}): up to date, skipped")
        else:
            try:
                summ = solve_mission(folder, cycle=str(mission_files[name]), objective=obj,
                                     grid=grid, costs=costs, progress=progress,
                                     overwrite=True)  # fmt: skip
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
        if tr:
            comparison_figures(tr, name, out / "dp" / name)
    bars([s for (n, o), s in summaries.items() if o in OBJECTIVES],
         out / "dp" / "fig24_summary.png")  # fmt: skip
    if ("munson", "fuel_table") in trajs:
        power_split(
            {"poly": trajs[("munson", "fuel")], "table": trajs[("munson", "fuel_table")]},
            "Fig. 14 — EMS with and without the polynomial fit (munson)",
            out / "dp" / "munson" / "fig14_poly_vs_table.png",
        )

    fronts = _fronts(out, grid, missions, mission_files, horizon_s, summaries, log)
    evaluation = _evaluate(out, grid, missions, mission_files, horizon_s, retrain, log)
    cfg, sources = load_vehicle_config_with_sources()
    page = write_index(
        out, grid=grid, horizon_s=horizon_s, vehicle=vehicle_table(cfg.model_dump(), sources),
        mission_stats=mission_stats, fits=json.loads((out / "maps" / "fits.json").read_text()),
        summaries=summaries, failures=failures, found=findings(summaries, trajs),
        evaluation=evaluation, machine=machine_name(), wall_s=time.perf_counter() - t_all,
        fronts=fronts,
    )  # fmt: skip
    log(f"report: {page} ({time.perf_counter() - t_all:.0f} s in all)")
    return page


_MARK = "reproduce.json"


def _own_folder(out: Path, grid: str, horizon_s, missions, overwrite: bool) -> Path:
    """Check the inputs and the folder before any part runs; mark the folder as ours."""
    from agents.inputs import InputError, check_out_dir, checked, resume_dir
    from dp_benchmark.grid import load_grid
    from exms_gym.missions import list_missions

    if horizon_s is not None and (
        isinstance(horizon_s, bool) or not isinstance(horizon_s, int) or horizon_s < 1
    ):
        raise InputError("horizon_s", f"the horizon must be a whole number of seconds >= 1, "
                         f"got {horizon_s!r}")  # fmt: skip
    with checked("grid"):
        load_grid(grid)
    unknown = [m for m in missions if m not in list_missions()]
    if unknown:
        raise InputError("missions", f"unknown missions {unknown}")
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


def _fronts(out, grid, missions, mission_files, horizon_s, summaries, log) -> dict:
    """The fuel–heat-exergy and fuel–destruction fronts of every mission, each a part of
    its own (skipped when up to date); the named strategies' points come from the
    summaries solved above."""
    from agents.pareto import pareto_front

    fronts = {}
    for name in missions:
        named = {o: summaries[(name, o)] for o in OBJECTIVES if (name, o) in summaries}
        for pair in FRONT_PAIRS:
            folder = out / "pareto" / f"{name}_{pair[0]}_{pair[1]}"
            stamp = _stamp(part="pareto", mission=name, pair=pair, points=FRONT_POINTS,
                           grid=grid, horizon=horizon_s)  # fmt: skip
            if _done(folder, stamp):
                log(f"pareto {name} {pair[0]}-{pair[1]}: up to date, skipped")
            else:
                t = time.perf_counter()
                pareto_front(folder, cycle=str(mission_files[name]), pair=pair,
                             points=FRONT_POINTS, grid=grid, named=named, overwrite=True,
                             log=lambda _: None)  # fmt: skip
                _mark(folder, stamp)
                log(f"pareto {name} {pair[0]}-{pair[1]}: {time.perf_counter() - t:.0f} s")
            fronts[(name, *pair)] = pd.read_csv(folder / "front.csv")
    return fronts


def _mission_figure(csv: Path, name: str, folder: Path) -> dict[str, float]:
    from agents.reports.missions import mission_figure
    from exms_gym.config import load_vehicle_config
    from exms_gym.demand import summarize
    from exms_gym.missions import load_mission

    cfg = load_vehicle_config()
    m = load_mission(csv)
    mission_figure(m, cfg, folder / f"fig13_{name}.png")
    stats = summarize(m, cfg)
    return {k: v for k, v in stats.items() if k != "name" and v is not None}


def _evaluate(out, grid, missions, mission_files, horizon_s, retrain, log) -> pd.DataFrame:
    """The online policies on every mission and objective against the DP optimum.

    With ``retrain`` the PPO and SAC policies are trained anew (into ``policies/``) with the
    shipped hyperparameters and evaluated in place of the shipped ones."""
    from agents.evaluate import BUILTIN_POLICIES, evaluate

    folder = out / "evaluate"
    stamp = _stamp(part="evaluate", grid=grid, horizon=horizon_s, missions=missions,
                   retrain=retrain)  # fmt: skip
    if _done(folder, stamp, "results.csv"):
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
                train(algo, obj, target, seed=0, resume=resume, overwrite=not resume)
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
                overwrite=True,  # this part is made again: what an earlier try left goes
            )  # fmt: skip
        )
    df = pd.concat(rows, ignore_index=True)
    df.to_csv(folder / "results.csv", index=False)
    _mark(folder, stamp)
    log(f"evaluate: {len(df)} runs in {time.perf_counter() - t:.0f} s")
    return df
