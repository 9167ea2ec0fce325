"""The mission tables of ``ExergyHEV-v0``: demand and the mission part of the observation.

Each mission's electrical demand P_req (Eq. 1) comes from
:func:`load_demand` (the same call the DP's reference makes), cached per mission,
auxiliary load and vehicle config. The
observation's mission columns are precomputed for every step k = 0..N, normalized by the
declared bounds below and saturated at them; a mission that exceeds a bound is refused.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from exms_gym.demand import compute_demand
from exms_gym.missions import load_mission

__all__ = [
    "GRADE_BOUND",
    "P_REQ_BOUND_W",
    "SPEED_BOUND_MPS",
    "as_mission_list",
    "check_bounds",
    "load_demand",
    "mission_observations",
]

#: declared physical bounds of the observation (SI)
P_REQ_BOUND_W = 500.0e3
SPEED_BOUND_MPS = 40.0
GRADE_BOUND = 0.3


def mission_observations(p_req, speed, grade, horizons: tuple[int, ...]) -> np.ndarray:
    """Normalized mission part of the observation at every step k = 0..N, [N + 1, m]."""
    n = p_req.size
    cum = np.concatenate([[0.0], np.cumsum(p_req)])
    k = np.arange(n + 1)
    cols = [np.append(p_req, 0.0) / P_REQ_BOUND_W]
    for h in horizons:
        a = np.minimum(k + 1, n)
        b = np.minimum(k + 1 + h, n)
        cnt = b - a
        mean = np.where(cnt > 0, (cum[b] - cum[a]) / np.maximum(cnt, 1), 0.0)
        cols.append(mean / P_REQ_BOUND_W)
    cols.append(np.append(speed, speed[-1]) / SPEED_BOUND_MPS)
    cols.append(np.append(grade, grade[-1]) / GRADE_BOUND)
    cols.append((n - k) / n)
    return np.clip(np.stack(cols, axis=1), -1.0, 1.0).astype(np.float64)


def check_bounds(name: str, p_req, speed, grade) -> None:
    """Refuse a mission whose demand, speed or grade exceeds the observation's bounds."""
    for label, arr, bound, unit, scale in (
        ("the demand P_req", p_req, P_REQ_BOUND_W, "kW", 1e-3),
        ("the speed", speed, SPEED_BOUND_MPS, "km/h", 3.6),
        ("the grade", grade, GRADE_BOUND, "%", 100.0),
    ):
        k = int(np.argmax(np.abs(arr)))
        if abs(arr[k]) > bound:
            raise ValueError(
                f"mission {name!r}: {label}, {arr[k] * scale:.1f} {unit} at step {k} "
                f"(t = {k} s), exceeds the observation bound of ExergyHEV-v0, "
                f"{bound * scale:g} {unit}"
            )


def as_mission_list(missions: Any) -> list[str | Path]:
    """One or several missions (names or cycle paths) as a non-empty list."""
    if isinstance(missions, str | Path):
        return [missions]
    if isinstance(missions, Sequence) and len(missions) > 0:
        for m in missions:
            if not isinstance(m, str | Path):
                raise ValueError(f"missions must hold names or paths, got {m!r}")
        return list(missions)
    raise ValueError(
        f"missions must be a mission name, a cycle file path or a non-empty list of them, "
        f"got {missions!r}"
    )


_DEMAND_CACHE: dict[tuple, tuple[str, np.ndarray, np.ndarray, np.ndarray]] = {}


def _mission_key(m: str | Path) -> tuple:
    p = Path(m)
    if isinstance(m, Path) or (p.suffix in (".csv", ".gz") and p.is_file()):
        if not p.is_file():
            return ("file", str(p), None)
        st = p.stat()
        return ("file", str(p.resolve()), (st.st_mtime_ns, st.st_size))
    return ("name", str(m), None)


def load_demand(mission: str | Path, cfg: Any, aux_power_kw: float | None):
    """(name, P_req, speed, grade) of a mission, arrays of its N steps, cached read-only."""
    key = (_mission_key(mission), aux_power_kw, cfg.digest())
    hit = _DEMAND_CACHE.get(key)
    if hit is None:
        m = load_mission(mission, aux_power_kw=aux_power_kw)
        d = compute_demand(m, cfg)
        hit = (m.name, np.asarray(d.p_req_w, float), np.asarray(d.speed_mps, float),
               np.asarray(d.grade, float))  # fmt: skip
        for arr in hit[1:]:
            arr.setflags(write=False)
        _DEMAND_CACHE[key] = hit
    return hit
