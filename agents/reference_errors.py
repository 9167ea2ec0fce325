"""The DP reference grid's own error against the paper grid, as stored.

``exms dp convergence --publish`` (:mod:`agents.convergence`) measures it per mission and
objective and stores it, with the digests of the vehicle and model it was measured on,
in ``agents/data/reference_error.json``; ``exms evaluate`` prints it beside each gap.
"""

from __future__ import annotations

import json
from pathlib import Path

from exms_gym.config import shipped_path

__all__ = ["REFERENCE_ERRORS", "reference_error"]

REFERENCE_ERRORS = shipped_path("agents", "data", "reference_error.json")


def reference_error(mission: str, objective: str, cfg_digest: str,
                    file: Path | None = None) -> float | None:  # fmt: skip
    """The stored |error| (percent) of the reference grid against the paper grid, or
    ``None`` where none was measured on this vehicle and model. (The DP source is recorded
    but not compared: a change of the solver's code that keeps its results leaves the
    grids' errors as they were; the solver's regression tests guard that.)"""
    from exms_gym.maps import model_version

    file = REFERENCE_ERRORS if file is None else file
    if not file.is_file():
        return None
    data = json.loads(file.read_text())
    if (data.get("config_digest"), data.get("model_version")) != (cfg_digest, model_version()):
        return None
    for e in data.get("errors", []):
        if (e["mission"], e["objective"]) == (mission, objective):
            return abs(float(e["error_pct"]))
    return None
