"""The :class:`Mission` record and the errors of the missions package."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


class MissionError(ValueError):
    """A mission that cannot be used; the message names the row and column, or the step."""


class MissionInfeasibleError(MissionError):
    """A mission whose traction demand exceeds what the powertrain delivers."""


def _frozen(name: str, x: object, n: int) -> FloatArray:
    arr = np.array(x, dtype=np.float64)
    if arr.ndim != 1 or arr.shape[0] != n:
        raise MissionError(f"{name} must be a 1-D array of {n} samples, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        k = int(np.argwhere(~np.isfinite(arr))[0, 0])
        raise MissionError(f"{name} is not finite at sample {k} (t = {k} s)")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Mission:
    """A driving mission sampled every second from t = 0.

    Attributes:
        name: short identifier (``munson``, ``udds``, or the stem of a user file).
        description: what the mission is, in a sentence or two.
        provenance: where its data come from, and any conversion applied on loading.
        time_s: sample times, 0, 1, ..., N (s); N + 1 samples.
        speed_mps: vehicle speed at each sample (m/s, >= 0).
        grade: road grade at each sample, rise over run (theta = arctan(grade)).
        aux_power_w: electrical power drawn by the auxiliaries at each sample (W, >= 0).
        dt_s: the sample step (s), always 1.
    """

    name: str
    description: str
    provenance: str
    time_s: FloatArray
    speed_mps: FloatArray
    grade: FloatArray
    aux_power_w: FloatArray
    dt_s: float = field(default=1.0)

    def __post_init__(self) -> None:
        n = np.asarray(self.time_s).shape[0] if np.ndim(self.time_s) == 1 else -1
        if n < 2:
            raise MissionError(f"mission {self.name!r}: needs at least two samples")
        for name in ("time_s", "speed_mps", "grade", "aux_power_w"):
            object.__setattr__(self, name, _frozen(name, getattr(self, name), n))
        if self.dt_s != 1.0:
            raise MissionError(f"mission {self.name!r}: dt_s must be 1.0, got {self.dt_s}")
        if not np.array_equal(self.time_s, np.arange(n, dtype=np.float64)):
            raise MissionError(f"mission {self.name!r}: time_s must be 0, 1, ..., {n - 1} s")
        if np.any(self.speed_mps < 0.0):
            k = int(np.argmax(self.speed_mps < 0.0))
            raise MissionError(f"mission {self.name!r}: negative speed at t = {k} s")
        if np.any(self.aux_power_w < 0.0):
            k = int(np.argmax(self.aux_power_w < 0.0))
            raise MissionError(f"mission {self.name!r}: negative auxiliary power at t = {k} s")

    @property
    def n_steps(self) -> int:
        """Number of 1 s steps N (one fewer than the samples)."""
        return self.time_s.shape[0] - 1

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1])

    @property
    def distance_steps_m(self) -> FloatArray:
        """Distance covered in each step (m), trapezoidal: (v_k + v_k+1) / 2 * dt."""
        return 0.5 * (self.speed_mps[1:] + self.speed_mps[:-1]) * self.dt_s

    @property
    def position_m(self) -> FloatArray:
        """Distance travelled at each sample (m), from 0."""
        return np.concatenate([[0.0], np.cumsum(self.distance_steps_m)])

    @property
    def distance_m(self) -> float:
        """Total distance (m)."""
        return float(np.sum(self.distance_steps_m))

    @property
    def elevation_m(self) -> float:
        """Net elevation gain (m), the trapezoidal integral of sin(theta) over distance."""
        s = np.sin(np.arctan(self.grade))
        return float(np.sum(0.5 * (s[1:] + s[:-1]) * self.distance_steps_m))

    @property
    def elevation_profile_m(self) -> FloatArray:
        """Elevation at each sample relative to the start (m)."""
        s = np.sin(np.arctan(self.grade))
        return np.concatenate([[0.0], np.cumsum(0.5 * (s[1:] + s[:-1]) * self.distance_steps_m)])
