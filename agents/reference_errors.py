"""The DP reference grid's own error against the paper grid, as stored.

``exms dp convergence --publish`` (:mod:`agents.convergence`) measures it per mission and
objective and stores it, with the digests of the vehicle and model it was measured on,
in ``agents/data/reference_error.json``; ``exms evaluate`` prints it beside each gap.
The whole table it came from (quick, reference and paper grid, with solve times) is kept
beside it, ``agents/data/convergence.csv``, for the ``exms reproduce`` report.
"""

from __future__ import annotations

import json
from pathlib import Path

from exms_gym.config import shipped_path

__all__ = ["CONVERGENCE_TABLE", "REFERENCE_ERRORS", "grid_key", "measured_on", "reference_error"]

REFERENCE_ERRORS = shipped_path("agents", "data", "reference_error.json")
CONVERGENCE_TABLE = shipped_path("agents", "data", "convergence.csv")


def _stored(file: Path | None) -> dict | None:
    """What ``file`` (default :data:`REFERENCE_ERRORS`) stores, or ``None`` if nothing."""
    file = REFERENCE_ERRORS if file is None else file
    return json.loads(file.read_text()) if file.is_file() else None


def measured_on(file: Path | None = None) -> dict[str, str] | None:
    """The digests the stored errors were measured on (vehicle configuration, model
    version, DP source, grid), or ``None`` where nothing is stored."""
    data = _stored(file)
    if data is None:
        return None
    return {k: str(data.get(k)) for k in ("config_digest", "model_version", "dp_source", "grid")}


def grid_key(grid: str | Path) -> str:
    """The digest of a grid's values (a shipped name or a file): the stored errors hold
    for the grid they were measured on, whatever its file is called."""
    import dataclasses

    from dp_benchmark.grid import load_grid
    from exms_gym.digest import digest

    return digest(repr(dataclasses.replace(load_grid(grid), name="")))


def reference_error(mission: str, objective: str, cfg_digest: str, grid: str | Path,
                    file: Path | None = None) -> float | None:  # fmt: skip
    """The stored |error| (percent) against the paper grid of the DP on ``grid``, or
    ``None`` where none was measured for that grid on this vehicle and model. (The DP
    source is recorded but not compared: a change of the solver's code that keeps its
    results leaves the grids' errors as they were; the solver's regression tests guard
    that.)"""
    from exms_gym.maps import model_version

    data = _stored(file)
    if data is None:
        return None
    key = (data.get("config_digest"), data.get("model_version"), data.get("grid"))
    if key != (cfg_digest, model_version(), grid_key(grid)):
        return None
    for e in data.get("errors", []):
        if (e["mission"], e["objective"]) == (mission, objective):
            return abs(float(e["error_pct"]))
    return None
