"""``exms sensitivity``: how far each uncertain parameter moves each of the paper's findings.

The study (:mod:`agents.sensitivity_spec`, ``configs/sweeps/sensitivity.yaml``,
docs/modelling.md §12) is one-at-a-time: the base profile, then one variant per value of
each parameter. Each variant is a DP sweep (:func:`agents.sweep.run_sweep`) of every
mission and objective with its trajectories, all into one results table, so that a rerun
runs only what is missing. Each variant's findings (:mod:`agents.reports.findings`) are
computed from its own results (:func:`variant_findings`), and
:mod:`agents.reports.sensitivity` draws the tornado charts and the tables of what flips.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Mapping
from contextlib import nullcontext
from pathlib import Path
from typing import Any

import pandas as pd

from agents.sensitivity_spec import (
    DEFAULT_STUDY,
    Study,
    StudyError,
    Variant,
    expand_study,
    load_study,
    value_at,
    variant_maps,
    variant_spec,
)
from agents.sweep_spec import SweepSpec, expand
from exms_gym.profiles import Vehicle, load_vehicle

__all__ = ["findings_frame", "results_table", "run_study", "sensitivity", "variant_findings"]

#: the file that marks a folder as a study's own
_MARK = "study.json"


def _variant_rows(spec: SweepSpec, table: pd.DataFrame) -> pd.DataFrame:
    keys = [r.key for r in expand(spec)]
    rows = table.set_index("run_key", drop=False)
    return rows.loc[[k for k in keys if k in rows.index]].reset_index(drop=True)


def variant_findings(
    study: Study, variant: Variant, table: pd.DataFrame, runs: Path
) -> list[Any]:  # fmt: skip
    """The findings of one variant, from its own rows of the results table and their
    trajectories in ``runs/trajectories``: each summary and trajectory is what
    :func:`agents.reports.findings.findings` takes; the operating-line findings come from
    the variant's own genset maps."""
    from agents.reports.findings import findings, map_findings
    from agents.reports.totals import poly_totals

    maps = variant_maps(variant)
    summaries: dict[tuple[str, str], dict[str, Any]] = {}
    trajectories: dict[tuple[str, str], pd.DataFrame] = {}
    failures: dict[tuple[str, str, str], str] = {}
    for row in _variant_rows(variant_spec(study, variant), table).to_dict("records"):
        key = (str(row["mission"]), str(row["objective"]))
        if row["status"] != "ok":
            failures[(*key, str(row["costs"]))] = str(row["error"])
            continue
        file = runs / "trajectories" / f"{row['run_key']}.csv"
        if not file.is_file():
            raise StudyError(f"{file}: the trajectory of a finished run is missing; delete its "
                             f"row from {runs / 'results.csv'} to run it again")  # fmt: skip
        traj = pd.read_csv(file)
        summ = dict(row)
        if study.costs == "poly" and maps is not None:  # NaN where a fit gives no total
            summ["poly"] = poly_totals(traj, maps, key[1])
        summaries[key] = summ
        trajectories[key] = traj
    lines = map_findings(maps) if maps is not None else []
    return [*lines, *findings(summaries, trajectories, failures)]


def _missing(study: Study, variants: list[Variant], runs: Path) -> list[Variant]:
    """The variants with a run not yet done (nor refused) in ``runs/results.csv``."""
    file = runs / "results.csv"
    if not file.is_file():
        return variants
    table = pd.read_csv(file, usecols=["run_key", "status"], dtype=str).fillna("")
    done = {k for k, s in zip(table["run_key"], table["status"], strict=True)
            if s in ("ok", "failed")}  # fmt: skip
    return [v for v in variants if any(r.key not in done for r in expand(variant_spec(study, v)))]


def run_study(
    study: Study, out: str | Path, *, base: Vehicle | str | Path | None = None,
    in_process: bool = False,
    num_cpus: int | None = None, progress: bool = True, log: Callable[[str], None] = print,
) -> pd.DataFrame:  # fmt: skip
    """Run every variant of ``study`` not yet in ``out/runs/results.csv``; return the
    findings of every variant (:func:`findings_frame`).

    The runs of all variants go to one results table (:func:`agents.sweep.run_sweep`,
    ``out/runs``), each run's trajectory beside it, appended as they finish; a rerun
    skips the runs done. The genset maps of each variant are built here once, before its
    runs, so that the workers read them from the cache.
    """
    from agents.ray_runtime import ray_session
    from agents.sweep import run_sweep

    out = Path(out)
    runs = out / "runs"
    variants = expand_study(study, base)
    todo = _missing(study, variants, runs)
    t0 = time.perf_counter()
    with ray_session(None, num_cpus) if todo and not in_process else nullcontext():
        for v in variants:
            if v not in todo:
                log(f"{v.name}: done, skipped")
                continue
            t = time.perf_counter()
            variant_maps(v)
            df = run_sweep(variant_spec(study, v), runs, progress=progress, in_process=in_process)
            failed = int((df["status"] != "ok").sum())
            log(f"{v.name}: {len(df)} runs ({failed} refused or failed) in "
                f"{time.perf_counter() - t:.0f} s")  # fmt: skip
    if todo:
        log(f"{len(todo)} variants run in {time.perf_counter() - t0:.0f} s")
    table = results_table(runs)
    found = {v.name: variant_findings(study, v, table, runs) for v in variants}
    return findings_frame(study, variants, found, base)


def results_table(runs: Path) -> pd.DataFrame:
    """The study's results table (``runs/results.csv``), one row per run key (the last)."""
    text = {c: str for c in ("run_key", "status", "error", "mission", "objective", "costs")}
    df = pd.read_csv(runs / "results.csv", dtype=text)
    df[list(text)] = df[list(text)].fillna("")
    return df.drop_duplicates("run_key", keep="last").reset_index(drop=True)


def findings_frame(
    study: Study, variants: list[Variant], found: Mapping[str, list[Any]],
    base: Vehicle | str | Path | None = None,
) -> pd.DataFrame:  # fmt: skip
    """Every finding of every variant, one row each: the variant (``variant``,
    ``parameter``, its ``label``, ``value`` and ``base_value``, a factor of 1 for a scale),
    the finding (``finding``, ``mission``, ``claim``), its metric (``metric``, ``unit``),
    the criterion (``op``, ``target``), our value (``metric_value``) and the ``verdict``.

    A finding of the base that a variant cannot measure (the DP refused a strategy it
    needs), or measures without a value (a total the polynomial fit cannot give), is a
    row of that variant all the same, with no value (``measured`` false): it
    meets no criterion, so its verdict is false.
    """
    from agents.reports.findings import holds

    cfg = load_vehicle(base).cfg
    first = variants[0].name
    rows = []
    for v in variants:
        p = study.parameters.get(v.parameter)
        base_value = None if p is None else value_at(cfg, p.set) if p.set else 1.0
        mine = {(f.finding, f.mission): f for f in found[v.name]}
        lost = [f for f in found[first] if (f.finding, f.mission) not in mine]
        for f in [*found[v.name], *lost]:
            c = f.claim
            value = f.value if (f.finding, f.mission) in mine else None
            measured = value is not None
            rows.append({"variant": v.name, "parameter": v.parameter,
                         "label": p.label if p is not None else "", "value": v.value,
                         "base_value": base_value, "finding": f.finding, "mission": f.mission,
                         "claim": c.claim, "metric": c.metric, "unit": c.unit, "op": c.op,
                         "target": c.target, "metric_value": value, "measured": measured,
                         "verdict": holds(value, c.criterion)})  # fmt: skip
    return pd.DataFrame(rows)


def sensitivity(
    out: str | Path, study: str | Path | None = None, *, vehicle: Any = None,
    in_process: bool = False,
    num_cpus: int | None = None, progress: bool = True, overwrite: bool = False,
    log: Callable[[str], None] = print,
) -> Path:  # fmt: skip
    """Run the study (default :data:`DEFAULT_STUDY`) around ``vehicle`` (a
    profile name, a vehicle file or a :class:`~exms_gym.profiles.Vehicle`; default the
    default profile) into ``out`` and write its outputs
    (:func:`agents.reports.sensitivity.write_sensitivity`); returns ``out``.

    ``out`` is the study's own folder: a rerun resumes into it (only the runs not done
    run); one holding anything else is refused, and ``overwrite`` empties it first.

    Raises:
        StudyError: an invalid study (before any run).
        InputError: an unknown vehicle (argument ``vehicle``), or ``out`` a file, not
            writable, or holding something else.
    """
    from agents.inputs import check_out_dir, checked_vehicle, resume_dir
    from agents.reports.sensitivity import heat_curves, variant_table, write_sensitivity
    from exms_gym.maps import model_version

    path = Path(study) if study is not None else DEFAULT_STUDY
    vehicle = checked_vehicle(vehicle)
    spec = load_study(path, vehicle)
    out = Path(out)
    check_out_dir(out, overwrite=True)
    ours = (out / _MARK).is_file()
    resume_dir(out, ours=ours, overwrite=overwrite,
               holds="is not empty and holds no earlier sensitivity study to resume")  # fmt: skip
    mark: dict[str, Any] = {"study": path.name, "calls": []}
    if ours:
        mark.update(json.loads((out / _MARK).read_text()))
    calls: list[dict[str, Any]] = mark.setdefault("calls", [])
    variants = expand_study(spec, vehicle)
    todo = _missing(spec, variants, out / "runs")
    (out / _MARK).write_text(json.dumps(mark) + "\n")  # so that an interrupted call resumes
    t0 = time.perf_counter()
    frame = run_study(spec, out, base=vehicle, in_process=in_process, num_cpus=num_cpus,
                      progress=progress, log=log)  # fmt: skip
    if todo:  # the calls that ran something: the study's run time is their sum
        calls.append({"base": vehicle.name, "variants_run": len(todo),
                      "wall_s": round(time.perf_counter() - t0, 1)})  # fmt: skip
    (out / _MARK).write_text(json.dumps(mark) + "\n")
    table = results_table(out / "runs")
    meta = {"study": path.name, "base": vehicle.name, "config_digest": vehicle.digest,
            "model_version": model_version(),
            "grid": spec.grid, "costs": spec.costs, "horizon_s": spec.horizon_s,
            "missions": spec.missions, "objectives": spec.objectives,
            "variants": len(variants), "runs": len(variants) * len(spec.missions) * len(spec.objectives),
            "run_time_s": round(sum(float(c["wall_s"]) for c in calls
                                    if c.get("base") == vehicle.name), 1),
            "this_call_s": round(time.perf_counter() - t0, 1),
            "runs_wall_s": round(sum(float(_variant_rows(variant_spec(spec, v), table)
                                           ["wall_time_s"].astype(float).sum())
                                     for v in variants), 1),
            "parameters": {n: {"label": p.label, "unit": p.unit, "keys": list(p.keys),
                               "kind": "set" if p.set else "scale", "values": p.values,
                               "with": p.with_, "source": p.source}
                           for n, p in spec.parameters.items()}}  # fmt: skip
    write_sensitivity(out, frame, meta, heat_curves(variants), variant_table(variants))
    log(f"sensitivity: {out} ({meta['this_call_s']:.0f} s)")
    return out
