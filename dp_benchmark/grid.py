"""Discretization grids of the DP: states SOC and T_gen, control P_batt.

A grid is a set of steps and, optionally, bounds; bounds left out are taken from the
stage model (the battery's SOC window, T0 to T_gen,max, the pack's power range). Two
grids ship in ``configs/dp/``; any YAML file with the same keys is a grid too.

Parameter | Unit | Default (quick / paper) | Source
--- | --- | --- | ---
d_soc | 1 | 0.001 / 0.0001 | paper §3.3 (paper grid)
d_temp_c | °C | 2.0 / 1.0 | paper §3.3 (paper grid)
d_p_batt_w | W | 1000 / 100 | paper §3.3 (paper grid)
soc_min, soc_max | 1 | model (0.4, 0.8) | vehicle config, battery window
temp_min_c, temp_max_c | °C | model (T0, first point >= T_gen,max) | vehicle config
p_batt_min_w, p_batt_max_w | W | model (pack limits) | cell-current limits over the window
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from exms_gym.config import config_path, read_yaml

_KEYS = (
    "d_soc",
    "d_temp_c",
    "d_p_batt_w",
    "soc_min",
    "soc_max",
    "temp_min_c",
    "temp_max_c",
    "p_batt_min_w",
    "p_batt_max_w",
)


class GridError(ValueError):
    """A grid that cannot be used; the message names the key."""


@dataclass(frozen=True)
class DPGrid:
    """Steps and optional bounds of the DP grid (None: take the bound from the model)."""

    d_soc: float
    d_temp_c: float
    d_p_batt_w: float
    soc_min: float | None = None
    soc_max: float | None = None
    temp_min_c: float | None = None
    temp_max_c: float | None = None
    p_batt_min_w: float | None = None
    p_batt_max_w: float | None = None
    name: str = "custom"

    def __post_init__(self) -> None:
        for key in ("d_soc", "d_temp_c", "d_p_batt_w"):
            v = getattr(self, key)
            if isinstance(v, bool) or not (
                isinstance(v, int | float) and math.isfinite(v) and v > 0
            ):
                raise GridError(f"grid step {key} must be a positive finite number, got {v!r}")
        for lo, hi in (
            ("soc_min", "soc_max"),
            ("temp_min_c", "temp_max_c"),
            ("p_batt_min_w", "p_batt_max_w"),
        ):
            a, b = getattr(self, lo), getattr(self, hi)
            for key, v in ((lo, a), (hi, b)):
                if v is not None and (
                    isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v)
                ):
                    raise GridError(f"grid bound {key} must be a finite number, got {v!r}")
            if a is not None and b is not None and not a < b:
                raise GridError(f"grid bounds need {lo} < {hi}, got {a} and {b}")

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class GridAxes:
    """The grid's axes, resolved against a stage model."""

    soc: np.ndarray  # [n_soc]
    temp_c: np.ndarray  # [n_temp]
    p_batt_w: np.ndarray  # [n_control], increasing
    grid: DPGrid

    @property
    def shape(self) -> tuple[int, int, int]:
        return self.soc.size, self.temp_c.size, self.p_batt_w.size

    def summary(self, n_stages: int) -> dict[str, Any]:
        return {
            "name": self.grid.name,
            "d_soc": self.grid.d_soc,
            "d_temp_c": self.grid.d_temp_c,
            "d_p_batt_w": self.grid.d_p_batt_w,
            "n_soc": int(self.soc.size),
            "n_temp": int(self.temp_c.size),
            "n_control": int(self.p_batt_w.size),
            "n_stages": int(n_stages),
        }


def uniform_axis(lo: float, hi: float, step: float, name: str, key: str = "step") -> np.ndarray:
    """Points lo, lo + step, ..., ending at hi (hi is on the axis up to 1e-9 of a step);
    ``key`` names the step in the error."""
    n = (hi - lo) / step
    n_int = round(n)
    if abs(n - n_int) > 1e-6:
        n_int = math.floor(n + 1e-9)
    if n_int < 1:
        raise GridError(f"{name} axis [{lo}, {hi}] with {key} = {step} has fewer than 2 points")
    return lo + step * np.arange(n_int + 1, dtype=np.float64)


def control_axis(p_min_w: float, p_max_w: float, step_w: float) -> np.ndarray:
    """Battery-power axis on multiples of the step (so that P_batt = 0 is a control)."""
    lo = math.ceil(p_min_w / step_w - 1e-9) * step_w
    hi = math.floor(p_max_w / step_w + 1e-9) * step_w
    if hi - lo < step_w * (1 - 1e-9):
        raise GridError(
            f"d_p_batt_w = {step_w:g} W leaves fewer than 2 controls (multiples of the step) "
            f"in the battery-power range [{p_min_w / 1e3:.1f}, {p_max_w / 1e3:.1f}] kW"
        )
    return uniform_axis(lo, hi, step_w, "p_batt_w", "d_p_batt_w")


def make_axes(grid: DPGrid, model: Any) -> GridAxes:
    """Resolve a grid's bounds against a stage model (``soc_min``, ``t0_c``, ...)."""
    soc_lo = model.soc_min if grid.soc_min is None else grid.soc_min
    soc_hi = model.soc_max if grid.soc_max is None else grid.soc_max
    t_lo = model.t0_c if grid.temp_min_c is None else grid.temp_min_c
    if grid.temp_max_c is None:
        # the first grid point at or above T_gen,max, so that the whole admissible range
        # (T0, T_gen,max] is on the grid (the solver treats states above it as infeasible)
        cells = math.ceil((model.t_gen_max_c - t_lo) / grid.d_temp_c - 1e-9)
        t_hi = t_lo + max(cells, 1) * grid.d_temp_c
    else:
        t_hi = grid.temp_max_c
    pb_lo, pb_hi = model.p_batt_range_w()
    if grid.p_batt_min_w is not None:
        pb_lo = grid.p_batt_min_w
    if grid.p_batt_max_w is not None:
        pb_hi = grid.p_batt_max_w
    if soc_lo < model.soc_min - 1e-12 or soc_hi > model.soc_max + 1e-12:
        raise GridError(
            f"grid SOC bounds [{soc_lo}, {soc_hi}] leave the model's window "
            f"[{model.soc_min}, {model.soc_max}]"
        )
    if grid.temp_max_c is not None and t_hi > model.t_gen_max_c + 1e-9:
        raise GridError(f"grid temp_max_c {t_hi} exceeds T_gen,max {model.t_gen_max_c}")
    if t_lo > model.t_gen_initial_c + 1e-9:
        raise GridError(
            f"grid temp_min_c {t_lo} lies above the initial generator temperature "
            f"{model.t_gen_initial_c} °C"
        )
    return GridAxes(
        soc=uniform_axis(soc_lo, soc_hi, grid.d_soc, "soc", "d_soc"),
        temp_c=uniform_axis(t_lo, t_hi, grid.d_temp_c, "temp_c", "d_temp_c"),
        p_batt_w=control_axis(pb_lo, pb_hi, grid.d_p_batt_w),
        grid=grid,
    )


def load_grid(name_or_path: str | Path) -> DPGrid:
    """A shipped grid by name (``quick``, ``paper``) or any YAML file with the grid keys."""
    path = Path(name_or_path)
    shipped_file = config_path("dp", f"{name_or_path}.yaml")
    if not path.suffix and shipped_file.exists():
        path = shipped_file
    if not path.exists():
        shipped = sorted(p.stem for p in config_path("dp").glob("*.yaml"))
        raise GridError(f"no grid {str(name_or_path)!r}: not a file and not one of {shipped}")
    if path.is_dir():
        raise GridError(f"{path}: a folder, not a grid file")
    data = read_yaml(path.read_bytes(), path, GridError) or {}
    if not isinstance(data, dict):
        raise GridError(f"{path}: a grid file must be a mapping of {_KEYS}")
    unknown = sorted(set(data) - set(_KEYS))
    if unknown:
        raise GridError(f"{path}: unknown grid keys {unknown}; known keys are {list(_KEYS)}")
    missing = [k for k in ("d_soc", "d_temp_c", "d_p_batt_w") if k not in data]
    if missing:
        raise GridError(f"{path}: missing grid keys {missing}")
    for k in _KEYS:
        v = data.get(k)
        if v is not None and (isinstance(v, bool) or not isinstance(v, int | float)):
            raise GridError(f"{path}: grid value {k} must be a number, got {v!r}")
    # Any: a step given as null stays None here and is refused by DPGrid's own check
    values: dict[str, Any] = {k: (None if data.get(k) is None else float(data[k])) for k in _KEYS}
    try:
        return DPGrid(**values, name=path.stem)
    except GridError as err:
        raise GridError(f"{path}: {err}") from None
