"""Reading and validating speed-profile CSV files (shipped cycles and user cycles).

A cycle file is a CSV (optionally gzip-compressed, ``.csv.gz``) whose header names each
column with its unit:

Column | Unit | Required | Notes
--- | --- | --- | ---
``time_s`` | s | yes | strictly increasing; shifted to start at 0
``speed_mps`` / ``speed_kmh`` / ``speed_mph`` | m/s, km/h, mph | one of them | >= 0
``grade`` / ``grade_pct`` | fraction, % | no (0) | rise over run, within +-60 %
``aux_power_w`` / ``aux_power_kw`` | W, kW | no (0) | >= 0

Refused, with a :class:`MissionError` naming the row (the data row, 1 for the first line
after the header) and the column: a file that is not UTF-8 text (or not gzip data under
a ``.gz`` name), a row with too many cells, an unknown or missing column, an empty,
non-numeric or NaN cell, a duplicated or decreasing time, a gap in time longer than
:data:`MAX_TIME_STEP_S`, a negative speed, a grade beyond +-60 %, an
acceleration beyond tyre-road adhesion (|a| > 9.81 m/s^2, friction coefficient 1 on dry
asphalt, the most any road vehicle can do without aerodynamic downforce), a negative
auxiliary power, and a cycle of more rows than :data:`MAX_CYCLE_ROWS` (10^6, about
11.6 days at 1 s; the environment variable ``EXMS_MAX_CYCLE_ROWS`` or the argument
``max_rows`` sets another limit), in the file or once resampled. Nothing is clipped.
Time steps that are not exactly 1 s are resampled to 1 s by linear interpolation, and
the note returned says so. Whether a particular
vehicle can follow the cycle is checked later, against its motors (:mod:`exms_gym.demand`).
"""

from __future__ import annotations

import gzip
import os
import re
import warnings
import zlib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType

import numpy as np
import pandas as pd

from exms_gym.missions.mission import FloatArray, MissionError

MAX_ABS_GRADE = 0.60
"""Largest grade accepted (fraction, rise over run)."""
MAX_ABS_ACCEL_MPS2 = 9.81
"""Largest acceleration accepted (m/s^2): adhesion limit, mu = 1 on dry asphalt."""
MAX_TIME_STEP_S = 10.0
"""Longest time step accepted (s): past it a logger dropped rows, and interpolating across
the hole would invent the driving in it (a 1 Hz or 10 Hz log that skips a few samples is
resampled, a cycle with a hole is refused)."""
MAX_CYCLE_ROWS = 1_000_000
"""Most rows of a cycle at 1 s (in the file, or once resampled), unless
``EXMS_MAX_CYCLE_ROWS`` says otherwise."""

# accepted column names and their factor to SI
_SPEED_UNITS = MappingProxyType({"speed_mps": 1.0, "speed_kmh": 1.0 / 3.6, "speed_mph": 0.44704})
_GRADE_UNITS = MappingProxyType({"grade": 1.0, "grade_pct": 0.01})
_AUX_UNITS = MappingProxyType({"aux_power_w": 1.0, "aux_power_kw": 1000.0})
_KNOWN = frozenset({"time_s", *_SPEED_UNITS, *_GRADE_UNITS, *_AUX_UNITS})


@dataclass(frozen=True, eq=False)
class CycleData:
    """The columns of a cycle file, converted to SI and sampled at 1 s from t = 0."""

    time_s: FloatArray
    speed_mps: FloatArray
    grade: FloatArray
    aux_power_w: FloatArray | None
    notes: tuple[str, ...]


def _pick(columns: list[str], units: Mapping[str, float], what: str, file: str) -> str | None:
    found = [c for c in columns if c in units]
    if len(found) > 1:
        raise MissionError(f"{file}: give {what} in one column only, found {found}")
    return found[0] if found else None


def _numeric(frame: pd.DataFrame, column: str, file: str) -> FloatArray:
    raw = frame[column]
    text = raw.str.strip()
    values = pd.to_numeric(text, errors="coerce").to_numpy(dtype=np.float64)
    bad = ~np.isfinite(values)
    if np.any(bad):
        i = int(np.argmax(bad))
        cell = text.iloc[i]
        why = "empty cell" if cell == "" else f"not a finite number ({cell!r})"
        raise MissionError(f"{file}: row {i + 1}, column {column!r}: {why}")
    return values


def _first(mask: np.ndarray) -> int:
    return int(np.argmax(mask))


def max_cycle_rows() -> int:
    """The row limit of a cycle: ``EXMS_MAX_CYCLE_ROWS`` if set, else :data:`MAX_CYCLE_ROWS`."""
    text = os.environ.get("EXMS_MAX_CYCLE_ROWS")
    if text is None:
        return MAX_CYCLE_ROWS
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 2:
        raise MissionError(f"EXMS_MAX_CYCLE_ROWS must be a whole number >= 2, got {text!r}")
    return value


def _read_frame(path: Path, max_rows: int) -> pd.DataFrame:
    file = str(path)
    gz = file.endswith(".gz")
    try:
        return pd.read_csv(path, dtype=str, keep_default_na=False, skipinitialspace=True,
                           encoding="utf-8-sig", nrows=max_rows + 1)  # fmt: skip
    except UnicodeDecodeError as err:
        raise MissionError(f"{file}: not UTF-8 text (byte at offset {err.start})") from None
    except pd.errors.EmptyDataError:
        raise MissionError(f"{file}: the file is empty") from None
    except pd.errors.ParserError as err:
        found = re.search(r"Expected (\d+) fields in line (\d+), saw (\d+)", str(err))
        if found:
            n, line, saw = (int(x) for x in found.groups())
            raise MissionError(f"{file}: row {line - 1}: {saw} cells where the header has "
                               f"{n}") from None  # fmt: skip
        raise MissionError(f"{file}: not a readable CSV file: {err}") from None
    except (gzip.BadGzipFile, EOFError, zlib.error) as err:
        if not gz:
            raise
        raise MissionError(f"{file}: not readable gzip data ({err}); a .gz name asks for a "
                           "gzip-compressed CSV") from None  # fmt: skip


def _header_hint(unknown: list[str]) -> str:
    """What an unknown header most likely is: another separator, a comment line, a name
    in other letter case."""
    first = unknown[0]
    for sep, name in ((";", "semicolons"), ("\t", "tabs"), ("|", "bars")):
        if sep in first:
            return (f"; the header reads as one column {first!r}: columns are separated by "
                    f"commas, not {name}")  # fmt: skip
    if first.startswith("#"):
        return "; the first line must be the header: comment lines are not read"
    lower = {k.lower(): k for k in _KNOWN}
    cased = [f"{c!r} for {lower[c.lower()]!r}" for c in unknown if c.lower() in lower]
    if cased:
        return f"; names are in lower case: {', '.join(cased)}"
    return ""


def read_cycle_csv(path: str | Path, max_rows: int | None = None) -> CycleData:
    """Read, validate and convert a cycle CSV; see the module docstring for the rules.

    Args:
        max_rows: the most rows at 1 s (default :func:`max_cycle_rows`)."""
    path = Path(path)
    file = str(path)
    if path.is_dir():
        raise MissionError(f"{file}: a folder, not a cycle file")
    if not path.is_file():
        raise MissionError(f"{file}: no such file")
    limit = max_cycle_rows() if max_rows is None else int(max_rows)
    frame = _read_frame(path, limit)
    if len(frame) > limit:
        raise MissionError(f"{file}: row {limit + 1}: the cycle has more than {limit} rows, "
                           "the limit (EXMS_MAX_CYCLE_ROWS)")  # fmt: skip
    columns = [str(c).strip() for c in frame.columns]
    frame.columns = columns
    unknown = [c for c in columns if c not in _KNOWN]
    if unknown:
        raise MissionError(
            f"{file}: unknown column(s) {unknown}; accepted: time_s, one of "
            f"{sorted(_SPEED_UNITS)}, optionally one of {sorted(_GRADE_UNITS)} and one of "
            f"{sorted(_AUX_UNITS)}{_header_hint(unknown)}"
        )
    if len(set(columns)) != len(columns):
        raise MissionError(f"{file}: duplicated column names in the header {columns}")
    if "time_s" not in columns:
        raise MissionError(f"{file}: missing column 'time_s'")
    speed_col = _pick(columns, _SPEED_UNITS, "the speed", file)
    if speed_col is None:
        raise MissionError(f"{file}: missing a speed column (one of {sorted(_SPEED_UNITS)})")
    grade_col = _pick(columns, _GRADE_UNITS, "the grade", file)
    aux_col = _pick(columns, _AUX_UNITS, "the auxiliary power", file)
    if len(frame) < 2:
        raise MissionError(f"{file}: needs at least two data rows, found {len(frame)}")

    t = _numeric(frame, "time_s", file)
    v = _numeric(frame, speed_col, file) * _SPEED_UNITS[speed_col]
    g = (
        _numeric(frame, grade_col, file) * _GRADE_UNITS[grade_col]
        if grade_col
        else np.zeros_like(t)
    )
    aux = _numeric(frame, aux_col, file) * _AUX_UNITS[aux_col] if aux_col else None

    dt = np.diff(t)
    if np.any(dt <= 0.0):
        i = _first(dt <= 0.0) + 1
        kind = "duplicated" if dt[i - 1] == 0.0 else "decreasing"
        raise MissionError(
            f"{file}: row {i + 1}, column 'time_s': {kind} time {t[i]:g} s after {t[i - 1]:g} s"
        )
    if np.any(dt > MAX_TIME_STEP_S):
        i = _first(dt > MAX_TIME_STEP_S) + 1
        raise MissionError(
            f"{file}: row {i + 1}, column 'time_s': a gap of {dt[i - 1]:g} s after "
            f"{t[i - 1]:g} s, longer than {MAX_TIME_STEP_S:g} s (rows missing; fill the gap "
            "or split the cycle there)"
        )
    if np.any(v < 0.0):
        i = _first(v < 0.0)
        raise MissionError(f"{file}: row {i + 1}, column {speed_col!r}: negative speed")
    if np.any(np.abs(g) > MAX_ABS_GRADE):
        i = _first(np.abs(g) > MAX_ABS_GRADE)
        raise MissionError(
            f"{file}: row {i + 1}, column {grade_col!r}: grade {g[i]:.4g} is beyond "
            f"+-{MAX_ABS_GRADE:g} (fraction; {100 * MAX_ABS_GRADE:g} %)"
        )
    accel = np.diff(v) / dt
    if np.any(np.abs(accel) > MAX_ABS_ACCEL_MPS2):
        i = _first(np.abs(accel) > MAX_ABS_ACCEL_MPS2) + 1
        raise MissionError(
            f"{file}: row {i + 1}, column {speed_col!r}: acceleration {accel[i - 1]:.3g} m/s^2 "
            f"from row {i} is beyond what a road vehicle can do (+-{MAX_ABS_ACCEL_MPS2} m/s^2)"
        )
    if aux is not None and np.any(aux < 0.0):
        i = _first(aux < 0.0)
        raise MissionError(f"{file}: row {i + 1}, column {aux_col!r}: negative auxiliary power")

    notes: list[str] = []
    if speed_col != "speed_mps":
        notes.append(f"speed converted from {speed_col}")
    if grade_col == "grade_pct":
        notes.append("grade converted from percent")
    if grade_col is None:
        notes.append("no grade column: flat road")
    if t[0] != 0.0:
        notes.append(f"time shifted by {-t[0]:g} s to start at 0")
        t = t - t[0]
    if not np.all(dt == 1.0):
        n = int(np.floor(t[-1] + 1e-9))
        if n < 1:
            raise MissionError(f"{file}: the cycle lasts {t[-1]:g} s, less than one 1 s step")
        if n + 1 > limit:
            i = _first(t > limit - 1)
            raise MissionError(
                f"{file}: row {i + 1}, column 'time_s': at {t[i]:g} s the cycle would be "
                f"resampled to {n + 1} rows at 1 s, beyond the limit of {limit} rows "
                "(EXMS_MAX_CYCLE_ROWS)"
            )
        grid = np.arange(n + 1, dtype=np.float64)
        steps = np.unique(dt)
        span = f"{steps.min():g}-{steps.max():g} s" if steps.size > 1 else f"{steps[0]:g} s"
        notes.append(
            f"resampled to 1 s by linear interpolation (time steps in the file: {span}"
            + (f"; last {t[-1] - n:g} s dropped" if t[-1] > n else "")
            + ")"
        )
        warnings.warn(f"{file}: {notes[-1]}", UserWarning, stacklevel=2)
        v, g = np.interp(grid, t, v), np.interp(grid, t, g)
        aux = np.interp(grid, t, aux) if aux is not None else None
        t = grid
    return CycleData(time_s=t, speed_mps=v, grade=g, aux_power_w=aux, notes=tuple(notes))


def write_cycle_csv(
    path: str | Path,
    speed_mps: np.ndarray,
    grade: np.ndarray,
    *,
    speed_decimals: int = 6,
    grade_decimals: int = 7,
) -> None:
    """Write a 1 s cycle as ``time_s,speed_mps,grade`` (gzip when the name ends in .gz)."""
    n = len(speed_mps)
    frame = pd.DataFrame(
        {
            "time_s": np.arange(n),
            "speed_mps": np.round(np.asarray(speed_mps, dtype=np.float64), speed_decimals),
            "grade": np.round(np.asarray(grade, dtype=np.float64), grade_decimals),
        }
    )
    compression = {"method": "gzip", "mtime": 0} if str(path).endswith(".gz") else None
    frame.to_csv(path, index=False, lineterminator="\n", compression=compression)
