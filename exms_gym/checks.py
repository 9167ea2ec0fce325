"""Argument checks shared by the models: a bad input is refused with its name, never clipped."""

from __future__ import annotations

import numpy as np


def finite(name: str, x: object) -> np.ndarray:
    """``x`` as a float array; ValueError naming ``name`` and the first NaN or infinite entry."""
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be numeric: {err}") from None
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        where = f" at index {idx}" if idx else ""
        raise ValueError(f"{name} must be finite (got NaN or infinite values), {arr[idx]}{where}")
    return arr


def positive(name: str, x: object) -> np.ndarray:
    """``x`` as a finite float array; ValueError naming ``name`` unless every entry is > 0."""
    arr = finite(name, x)
    if np.any(arr <= 0.0):
        raise ValueError(f"{name} must be positive (minimum given {arr.min()!r})")
    return arr
