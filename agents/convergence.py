"""Grid convergence of the DP: quick → reference → paper grid, per mission and objective.

An online policy's gap is only as good as the DP it is measured against. This module
solves each (mission, objective) on a sequence of grids, finest last, and tabulates the
SOC-corrected objective total of each (the quantity every gap is measured against, in the
objective's report unit), its solve time and its error against the finest grid.

:func:`publish_reference_errors` stores the reference grid's error against the paper
grid, with the digests of what it was measured on, in ``agents/data/reference_error.json``:
``exms evaluate`` prints it beside each gap, and a stored error measured on another
vehicle or model is not used (:func:`reference_error` says ``None``).

Each solve is a part of its own (``OUT/<mission>/<objective>/<grid>/``), stamped with its
inputs: an interrupted run resumes with the solves not yet done, and ``convergence.csv``
is rewritten after each solve.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from agents import reference_errors
from agents.stamps import done, mark, stamp
from exms_gym.cache import atomic_write
from exms_gym.objectives import OBJECTIVES, report_unit

__all__ = [
    "GRIDS",
    "convergence",
    "publish_reference_errors",
]

#: the grids of the table, coarsest first; the last is the one the others are held to
GRIDS = ("quick", "reference", "paper")
MISSIONS = ("munson", "munson-slope", "munson-slope-aux40")
COLUMNS = ("mission", "objective", "grid", "status", "value", "unit", "soc_final",
           "solve_time_s", "error_pct")  # fmt: skip


def _solve(folder: Path, mission: str, objective: str, grid: str, log) -> dict[str, Any]:
    """One solve as a stamped part: its row of the table.

    The solve is :func:`agents.evaluate.dp_reference`'s, the very reference every gap of
    ``exms evaluate`` is measured against (and cached for it): the DP's controls replayed
    in the environment, their objective SOC-corrected."""
    from agents.evaluate import dp_reference
    from dp_benchmark.grid import load_grid
    from dp_benchmark.solver import InfeasibleProblemError
    from exms_gym.powertrain import Powertrain

    unit, factor = report_unit(objective)
    value = stamp(part="convergence", mission=mission, objective=objective,
                  grid=repr(load_grid(grid)))  # fmt: skip
    row: dict[str, Any] = {"mission": mission, "objective": objective,
                           "grid": Path(grid).stem, "unit": unit}  # fmt: skip
    if done(folder, value, "row.json"):
        log(f"{mission} {objective} {row['grid']}: up to date, skipped")
        return json.loads((folder / "row.json").read_text())
    t = time.perf_counter()
    try:
        ref = dp_reference(Powertrain(objective=objective), mission, grid=grid)
    except InfeasibleProblemError as err:
        row.update(status=f"refused: {err}", value=float("nan"), soc_final=float("nan"),
                   solve_time_s=time.perf_counter() - t)  # fmt: skip
    else:
        row.update(
            status="solved",
            value=ref.soc_corrected * factor,
            soc_final=float(ref.trajectory.soc_final),
            solve_time_s=ref.solve_time_s,
        )
    folder.mkdir(parents=True, exist_ok=True)
    atomic_write(folder / "row.json", lambda f: f.write_text(json.dumps(row)))
    mark(folder, value)
    log(f"{mission} {objective} {row['grid']}: {row['status']}, {row['value']:.6g} {unit} "
        f"in {row['solve_time_s']:.1f} s")  # fmt: skip
    return row


def _with_errors(rows: list[dict[str, Any]], finest: str) -> pd.DataFrame:
    frame = pd.DataFrame(rows, columns=[c for c in COLUMNS if c != "error_pct"])
    ref = frame[frame.grid == finest].set_index(["mission", "objective"])["value"]
    key = list(zip(frame.mission, frame.objective, strict=True))
    base = pd.Series([ref.get(k, float("nan")) for k in key], index=frame.index)
    frame["error_pct"] = 100.0 * (frame.value - base) / base
    return frame


def _write_table(file: Path, table: pd.DataFrame) -> None:
    atomic_write(file, lambda f: table.to_csv(f, index=False))


def convergence(
    out: str | Path,
    missions: Sequence[str] = MISSIONS,
    objectives: Sequence[str] = OBJECTIVES,
    grids: Sequence[str] = GRIDS,
    log: Callable[[str], None] = print,
    overwrite: bool = False,
) -> pd.DataFrame:
    """Solve every (mission, objective) on every grid into ``out``; the table, also written
    to ``out/convergence.csv`` after each solve.

    Raises:
        InputError: an unknown grid, mission or objective, or ``out`` not a folder we may
            write, before any solve runs.
    """
    from agents.inputs import InputError, checked, resume_dir
    from dp_benchmark.grid import load_grid
    from exms_gym.missions import load_mission
    from exms_gym.objectives import check_objective

    if not grids or not missions or not objectives:
        raise InputError("grids", "give at least one grid, mission and objective")
    with checked("grids"):
        for g in grids:
            load_grid(g)
    with checked("missions"):
        for m in missions:
            load_mission(m)
    with checked("objectives"):
        objectives = [check_objective(o) for o in objectives]
    out = Path(out)
    ours = (out / "convergence.csv").is_file()
    out = resume_dir(out, ours=ours, overwrite=overwrite,
                     holds="holds something other than a convergence run")  # fmt: skip
    rows: list[dict[str, Any]] = []
    for m in missions:
        for o in objectives:
            for g in grids:
                rows.append(_solve(out / m / o / Path(g).stem, m, o, g, log))
                _write_table(out / "convergence.csv", _with_errors(rows, Path(grids[-1]).stem))
    return _with_errors(rows, Path(grids[-1]).stem)


def publish_reference_errors(table: pd.DataFrame, reference_grid: str | Path = "reference",
                             file: Path | None = None) -> Path:  # fmt: skip
    """Store the error of ``reference_grid`` (the table's rows of that grid's name) against
    the ``paper`` grid, per (mission, objective), with the digests of the vehicle, the
    model and the grid's values it was measured on, in ``file``; the whole table beside it
    (``convergence.csv``, for the report). Returns ``file``."""
    from dp_benchmark.source import source_digest
    from exms_gym.config import load_vehicle_config
    from exms_gym.maps import model_version

    file = reference_errors.REFERENCE_ERRORS if file is None else file
    ref = table[table.grid == Path(reference_grid).stem]
    if ref.empty or not (table.grid == "paper").any():
        raise ValueError(f"the table needs both the {Path(reference_grid).stem} and the "
                         "paper grid")  # fmt: skip
    errors = [
        {"mission": r.mission, "objective": r.objective, "error_pct": float(r.error_pct),
         "reference_solve_time_s": float(r.solve_time_s)}
        for r in ref.itertuples() if r.status == "solved"
    ]  # fmt: skip
    data = {"config_digest": load_vehicle_config().digest(), "model_version": model_version(),
            "dp_source": source_digest(), "grid": reference_errors.grid_key(reference_grid),
            "errors": errors}  # fmt: skip
    atomic_write(file, lambda f: f.write_text(json.dumps(data, indent=1) + "\n"))
    _write_table(file.with_name(reference_errors.CONVERGENCE_TABLE.name), table)
    return file
