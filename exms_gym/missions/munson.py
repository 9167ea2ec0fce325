"""Synthetic approximations of the paper's Munson test course missions (Fig. 13).

The paper runs its strategies over two missions on the Munson test course (Aberdeen
Test Center): a constant speed with no slope, and the same speed over a varying slope.
No speed or grade data of that course are public, so these profiles are *synthetic*,
built to the description in the paper and docs/modelling.md §8, not measured:

- speed: at rest, a smooth (raised-cosine) ramp to the cruise speed, a constant cruise,
  a smooth ramp back to rest; 20 mph (8.94 m/s) over 30 min by default, ramps of 40 s
  (peak acceleration pi/2 * v / T = 0.35 m/s^2, gentle for a 13.4 t truck);
- grade (sloped variant): a function of the distance travelled, built from the
  elevation of a closed loop, z(s) = sum_j a_j [sin(2 pi j s / D + phi_j) - sin(phi_j)]
  over the mission distance D, so that z(0) = z(D) = 0: the course ends at its starting
  elevation. The harmonics j span hill lengths of about 0.4 to 2 km with amplitudes
  falling as j^-1.5; phases and amplitudes come from ``numpy.random.default_rng(seed)``.
  sin(theta) = dz/ds, and the whole profile is scaled so that the steepest grade,
  tan(theta), is ``max_grade`` (6 %).

``scripts/generate_munson.py`` writes the shipped files from these functions; a test
checks that they regenerate to the same numbers.
"""

from __future__ import annotations

import numpy as np

from exms_gym.missions.mission import FloatArray

MPH = 0.44704
DEFAULT_SEED = 20231010
DEFAULT_CRUISE_MPS = 20.0 * MPH
DEFAULT_DURATION_S = 1800
DEFAULT_RAMP_S = 40
DEFAULT_MAX_GRADE = 0.06


def munson_speed_mps(
    duration_s: int = DEFAULT_DURATION_S,
    cruise_mps: float = DEFAULT_CRUISE_MPS,
    ramp_s: int = DEFAULT_RAMP_S,
) -> FloatArray:
    """Speed at t = 0, 1, ..., duration_s: raised-cosine ramps around a constant cruise."""
    if duration_s <= 2 * ramp_s or ramp_s < 1:
        raise ValueError(f"need duration_s > 2 * ramp_s >= 2, got {duration_s}, {ramp_s}")
    if cruise_mps <= 0.0:
        raise ValueError(f"cruise_mps must be > 0, got {cruise_mps}")
    t = np.arange(duration_s + 1, dtype=np.float64)
    up = np.clip(t / ramp_s, 0.0, 1.0)
    down = np.clip((duration_s - t) / ramp_s, 0.0, 1.0)
    shape = 0.5 * (1.0 - np.cos(np.pi * np.minimum(up, down)))
    return cruise_mps * shape


def loop_grade(
    position_m: FloatArray,
    total_m: float,
    seed: int = DEFAULT_SEED,
    max_grade: float = DEFAULT_MAX_GRADE,
    hill_lengths_m: tuple[float, float] = (400.0, 2000.0),
) -> FloatArray:
    """Grade (rise over run) at each distance of a closed loop of length ``total_m``."""
    if not 0.0 < max_grade < 1.0:
        raise ValueError(f"max_grade must lie in (0, 1), got {max_grade}")
    j_lo = max(1, int(round(total_m / hill_lengths_m[1])))
    j_hi = max(j_lo, int(round(total_m / hill_lengths_m[0])))
    j = np.arange(j_lo, j_hi + 1, dtype=np.float64)
    rng = np.random.default_rng(seed)
    amp = rng.normal(size=j.size) * j**-1.5
    phase = rng.uniform(0.0, 2.0 * np.pi, size=j.size)
    k = 2.0 * np.pi * j / total_m
    s = np.asarray(position_m, dtype=np.float64)
    # dz/ds of z(s) = sum a_j [sin(k_j s + phi_j) - sin(phi_j)]
    slope = np.sum(amp * k * np.cos(k * s[:, None] + phase), axis=1)
    # the steepest point over a fine grid of the loop and the samples sets the scale
    fine = np.linspace(0.0, total_m, 50 * int(j_hi) + 1)[:, None]
    peak = max(
        np.max(np.abs(np.sum(amp * k * np.cos(k * fine + phase), axis=1))),
        np.max(np.abs(slope)),
    )
    sin_theta = slope * (max_grade / np.sqrt(1.0 + max_grade**2)) / peak
    return sin_theta / np.sqrt(1.0 - sin_theta**2)


def munson_profiles(seed: int = DEFAULT_SEED) -> dict[str, tuple[FloatArray, FloatArray]]:
    """The shipped profiles as ``{file stem: (speed_mps, grade)}``."""
    v = munson_speed_mps()
    position = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]))])
    grade = loop_grade(position, float(position[-1]), seed=seed)
    return {"munson": (v, np.zeros_like(v)), "munson_slope": (v, grade)}
