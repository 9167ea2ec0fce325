"""The Gymnasium environment ``ExergyHEV-v0``: the series HEV's energy management, one
mission per episode, on the powertrain model that the DP solves.

The physics is :mod:`exms_gym.powertrain`'s, called through its compiled element
functions; this module adds the command mapping, the nearest-feasible command, the
reward and the observation, in one numba kernel shared with
:class:`~exms_gym.vector_env.ExergyHEVVectorEnv` (so that one environment and a batch of
them are the same arithmetic).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numba as nb
import numpy as np
from gymnasium import spaces

from exms_gym.powertrain import (
    OBJECTIVES,
    Powertrain,
    Reason,
    _bilinear,
    _interp_uniform,
    _step_elem,
)
from exms_gym.soc_correction import SocCorrection, ocv_integral_elem

__all__ = ["ExergyHEVEnv", "EnvCore", "INFO_KEYS", "REWARD_SCALE", "DEFAULT_WEIGHTS"]

#: per-objective reward scale: the running cost over one 1 s step is divided by it, so
#: that a step at a few hundred kW of genset output costs about one
REWARD_SCALE: dict[str, float] = {
    "fuel": 0.01,  # kg
    "exergy_destruction": 1.0e5,  # J
    "heat_exergy": 5.0e4,  # J
}
#: reward weights: the running cost, the quadratic SOC term, the terminal charge term
DEFAULT_WEIGHTS: dict[str, float] = {"cost": 1.0, "soc": 0.0, "terminal": 1.0}

#: declared physical bounds of the observation (SI)
P_REQ_BOUND_W = 500.0e3
SPEED_BOUND_MPS = 40.0
GRADE_BOUND = 0.3
T_GEN_MARGIN_K = 20.0
ACTION_TOL = 1e-6

INFO_KEYS = (
    "reward_cost", "reward_soc", "reward_terminal", "cost", "cost_step", "fuel_kg_s",
    "x_dest_genset_w", "x_heat_genset_w", "p_loss_gen_w", "speed_eng_rpm", "torque_eng_nm",
    "p_req_w", "p_gen_cmd_w", "p_gen_w", "p_batt_cmd_w", "p_batt_w", "p_brake_w",
    "p_gen_clip_w", "p_batt_clip_w", "p_batt_lo_w", "p_batt_hi_w", "constraint_code",
    "sustainable", "reason", "soc", "t_gen_c", "i_batt_a", "i_cell_a", "soc_correction",
    "cum_cost", "cum_fuel_kg", "step",
)  # fmt: skip
_N_OUT = len(INFO_KEYS) + 1  # + the total reward, stored first
_REWARD = 0
_I = {k: i + 1 for i, k in enumerate(INFO_KEYS)}
CONSTRAINT_NAMES = tuple(r.name.lower() for r in Reason)

# state columns: soc, t_gen_c, k, soc0, cum_cost, cum_fuel, mission offset, mission steps
_S_SOC, _S_T, _S_K, _S_SOC0, _S_COST, _S_FUEL, _S_OFF, _S_N = range(8)
_N_STATE = 8
# env parameters
_E_DT, _E_SCALE, _E_WC, _E_WS, _E_WT, _E_SOCW, _E_TLO, _E_TSPAN = range(8)


# --- the kernel ----------------------------------------------------------------------------
@nb.njit(cache=True, inline="always")
def _p_of_i(ocv, r0, i):
    return ocv * i - r0 * i * i


@nb.njit(cache=True)
def _feasible_interval(
    soc, t_c, p_req, dt, bp, ocv_tab, r0_tab, gp, tp, tables, lo_v, lo_c, hi_v, hi_c
):
    """Bounds on P_batt at this state: lower ones in lo_v (codes lo_c), upper in hi_v."""
    ocv = _interp_uniform(soc, bp[0], bp[1], ocv_tab)
    r0 = _interp_uniform(soc, bp[0], bp[1], r0_tab)
    n_par = bp[3]
    i_peak = ocv / (2.0 * r0)
    i_max = bp[5] * n_par
    i_min = bp[4] * n_par
    # upper bounds: discharge current, Eq. (5) solvable, SOC_next >= SOC_min, P_gen >= min
    if i_max < i_peak:
        hi_v[0] = _p_of_i(ocv, r0, i_max)
        hi_c[0] = 1
    else:
        hi_v[0] = _p_of_i(ocv, r0, i_peak)
        hi_c[0] = 2
    i_soc = (soc - bp[6]) * bp[2] / dt
    hi_v[1] = _p_of_i(ocv, r0, min(i_soc, i_peak))
    hi_c[1] = 3
    regen = -p_req if p_req < 0.0 else 0.0
    hi_v[2] = p_req - tp[4] + regen
    hi_c[2] = 5
    # lower bounds: charge current, SOC_next <= SOC_max, P_gen <= max, T_gen,next <= max
    lo_v[0] = _p_of_i(ocv, r0, i_min)
    lo_c[0] = 1
    lo_v[1] = _p_of_i(ocv, r0, min((soc - bp[7]) * bp[2] / dt, i_peak))
    lo_c[1] = 4
    lo_v[2] = p_req - tp[5]
    lo_c[2] = 6
    # the largest P_gen whose losses keep T_gen,next <= T_gen,max (losses rise with P_gen)
    allow = (tp[3] - t_c) * tp[2] / dt - tp[1] * (tp[0] - t_c)
    loss_tab = tables[3]
    n_p = int(gp[2])
    p_t = np.inf
    if _bilinear(t_c, tp[5], gp, loss_tab) > allow:
        prev = _bilinear(t_c, gp[0], gp, loss_tab)
        if prev > allow:
            p_t = gp[0] - (prev - allow)  # already too hot at P_gen,min: a violation in W
        else:
            for k in range(1, n_p):
                p_k = gp[0] + k * gp[1]
                cur = _bilinear(t_c, p_k, gp, loss_tab)
                if cur > allow:
                    p_t = p_k - gp[1] + (allow - prev) / (cur - prev) * gp[1]
                    break
                prev = cur
    lo_v[3] = p_req - p_t
    lo_c[3] = 8


@nb.njit(cache=True)
def _violation(pb, lo_v, hi_v):
    v = 0.0
    for j in range(lo_v.size):
        if lo_v[j] > pb:
            v += lo_v[j] - pb
    for j in range(hi_v.size):
        if pb > hi_v[j]:
            v += pb - hi_v[j]
    return v


@nb.njit(cache=True)
def _step_batch(
    st,
    cmd,
    cmd_is_p_batt,
    skip,
    p_req_all,
    mobs_all,
    bp,
    ocv_tab,
    r0_tab,
    gp,
    tp,
    tables,
    coeffs,
    use_poly,
    cost_row,
    ep,
    cs,
    cum_tab,
    out,
    obs,
):
    """Advance every row of ``st`` not in ``skip`` by one step; ``cmd`` is the action in
    [-1, 1], or P_batt (W) when ``cmd_is_p_batt``."""
    lo_v = np.empty(4)
    hi_v = np.empty(3)
    lo_c = np.empty(4, np.int64)
    hi_c = np.empty(3, np.int64)
    dt = ep[_E_DT]
    n_mobs = mobs_all.shape[1]
    for e in range(st.shape[0]):
        if skip[e]:
            continue
        soc = st[e, _S_SOC]
        t_c = st[e, _S_T]
        k = int(st[e, _S_K])
        off = int(st[e, _S_OFF])
        n = int(st[e, _S_N])
        p_req = p_req_all[off + k]
        if cmd_is_p_batt:
            pb_cmd = cmd[e]
            p_gen_cmd = p_req - pb_cmd
        else:
            p_gen_cmd = tp[4] + 0.5 * (cmd[e] + 1.0) * (tp[5] - tp[4])
            pb_cmd = p_req - p_gen_cmd
        _feasible_interval(
            soc, t_c, p_req, dt, bp, ocv_tab, r0_tab, gp, tp, tables, lo_v, lo_c, hi_v, hi_c
        )
        j_lo = np.argmax(lo_v)
        j_hi = np.argmin(hi_v)
        lo = lo_v[j_lo]
        hi = hi_v[j_hi]
        code = 0
        sustainable = 1.0
        if lo <= hi:
            pb = pb_cmd
            if pb < lo:
                pb = lo
                code = lo_c[j_lo]
            elif pb > hi:
                pb = hi
                code = hi_c[j_hi]
        else:
            # no command meets every constraint: the one of least total violation (W)
            sustainable = 0.0
            best = _violation(pb_cmd, lo_v, hi_v)
            pb = pb_cmd
            code = lo_c[j_lo]
            for j in range(lo_v.size + hi_v.size):
                cand = lo_v[j] if j < lo_v.size else hi_v[j - lo_v.size]
                if not np.isfinite(cand):
                    continue
                v = _violation(cand, lo_v, hi_v)
                if v < best:
                    best = v
                    pb = cand
                    code = lo_c[j] if j < lo_v.size else hi_c[j - lo_v.size]
        r = _step_elem(
            soc, t_c, pb, p_req, dt, bp, ocv_tab, r0_tab, gp, tp, tables, coeffs, use_poly, cost_row
        )
        soc_n = r[0]
        t_n = r[1]
        cost = r[4]
        cost_step = cost * dt
        r_cost = -ep[_E_WC] * cost_step / ep[_E_SCALE]
        dev = (soc_n - st[e, _S_SOC0]) / ep[_E_SOCW]
        r_soc = -ep[_E_WS] * dev * dev
        k1 = k + 1
        corr = 0.0
        r_term = 0.0
        if k1 >= n:
            f0 = ocv_integral_elem(st[e, _S_SOC0], cs[0], cs[1], ocv_tab, cum_tab)
            f1 = ocv_integral_elem(soc_n, cs[0], cs[1], ocv_tab, cum_tab)
            corr = cs[3] * cs[2] * (f0 - f1)
            r_term = -ep[_E_WT] * corr / ep[_E_SCALE]
        st[e, _S_SOC] = soc_n
        st[e, _S_T] = t_n
        st[e, _S_K] = k1
        st[e, _S_COST] += cost_step
        st[e, _S_FUEL] += r[5] * dt
        o = out[e]
        o[_REWARD] = r_cost + r_soc + r_term
        o[1] = r_cost
        o[2] = r_soc
        o[3] = r_term
        o[4] = cost
        o[5] = cost_step
        o[6] = r[5]
        o[7] = r[6]
        o[8] = r[7]
        o[9] = r[8]
        o[10] = r[9]
        o[11] = r[10]
        o[12] = p_req
        o[13] = p_gen_cmd
        o[14] = r[2]
        o[15] = pb_cmd
        o[16] = pb
        o[17] = r[3]
        o[18] = r[2] - p_gen_cmd
        o[19] = pb - pb_cmd
        o[20] = lo
        o[21] = hi
        o[22] = code
        o[23] = sustainable
        o[24] = r[13]
        o[25] = soc_n
        o[26] = t_n
        o[27] = r[11]
        o[28] = r[12]
        o[29] = corr
        o[30] = st[e, _S_COST]
        o[31] = st[e, _S_FUEL]
        o[32] = k1
        _observe(st, e, mobs_all, ep, obs, n_mobs)


@nb.njit(cache=True, inline="always")
def _observe(st, e, mobs_all, ep, obs, n_mobs):
    obs[e, 0] = min(max(st[e, _S_SOC], 0.0), 1.0)
    tn = (st[e, _S_T] - ep[_E_TLO]) / ep[_E_TSPAN]
    obs[e, 1] = min(max(tn, 0.0), 1.0)
    row = int(st[e, _S_OFF]) + int(st[e, _S_K])
    for j in range(n_mobs):
        obs[e, 2 + j] = mobs_all[row, j]


@nb.njit(cache=True)
def _observe_batch(st, mobs_all, ep, obs):
    for e in range(st.shape[0]):
        _observe(st, e, mobs_all, ep, obs, mobs_all.shape[1])


# --- missions ------------------------------------------------------------------------------
_DEMAND_CACHE: dict[tuple, tuple[str, np.ndarray, np.ndarray, np.ndarray]] = {}


def _mission_key(m: str | Path) -> tuple:
    p = Path(m)
    if isinstance(m, Path) or (p.suffix in (".csv", ".gz") and p.is_file()):
        if not p.is_file():
            return ("file", str(p), None)
        st = p.stat()
        return ("file", str(p.resolve()), (st.st_mtime_ns, st.st_size))
    return ("name", str(m), None)


def load_demand(mission: str | Path, cfg, aux_power_kw: float | None):
    """(name, P_req, speed, grade) of a mission, arrays of its N steps, cached."""
    from exms_gym.demand import compute_demand
    from exms_gym.missions import load_mission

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


def _check_bounds(name: str, p_req, speed, grade) -> None:
    for label, arr, bound in (
        ("P_req", p_req, P_REQ_BOUND_W),
        ("speed", speed, SPEED_BOUND_MPS),
        ("grade", grade, GRADE_BOUND),
    ):
        k = int(np.argmax(np.abs(arr)))
        if abs(arr[k]) > bound:
            raise ValueError(
                f"mission {name!r}: {label} = {arr[k]:g} at step {k} exceeds the observation "
                f"bound {bound:g} (SI) of ExergyHEV-v0"
            )


def _as_mission_list(missions) -> list[str | Path]:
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


class EnvCore:
    """Everything an environment needs, shared by the single and the vector environment.

    Builds the powertrain (or takes one), the SOC correction, the missions' demand and
    observation tables (concatenated, with offsets), and the parameter arrays of the
    kernel. Validates every argument with a message that names it.
    """

    def __init__(
        self,
        objective: str = "fuel",
        missions: str | Path | Sequence[str | Path] = "munson-slope",
        aux_power_kw: float | None = None,
        soc_initial: float | tuple[float, float] = 0.6,
        t_gen_initial_c: float | None = None,
        costs: str = "poly",
        preview_horizons_s: Sequence[float] = (10, 30, 60),
        reward_scale: float | None = None,
        reward_weights: dict[str, float] | None = None,
        powertrain: Powertrain | None = None,
        cfg=None,
    ):
        if objective not in OBJECTIVES:
            raise ValueError(f"unknown objective {objective!r}; expected one of {OBJECTIVES}")
        if costs not in ("poly", "table"):
            raise ValueError(f"unknown costs {costs!r}; expected 'poly' or 'table'")
        if powertrain is None:
            powertrain = Powertrain(cfg, objective=objective, costs=costs)
        elif powertrain.objective != objective or powertrain.costs != costs:
            raise ValueError(
                f"powertrain is for ({powertrain.objective!r}, {powertrain.costs!r}), "
                f"the environment for ({objective!r}, {costs!r})"
            )
        pt = self.pt = powertrain
        self.objective, self.costs = objective, costs

        if isinstance(soc_initial, int | float) and not isinstance(soc_initial, bool):
            lo = hi = float(soc_initial)
        elif isinstance(soc_initial, Sequence) and len(soc_initial) == 2:
            lo, hi = float(soc_initial[0]), float(soc_initial[1])
        else:
            raise ValueError(f"soc_initial must be a number or a (low, high) pair, got "
                             f"{soc_initial!r}")  # fmt: skip
        if not (pt.soc_min <= lo <= hi <= pt.soc_max):
            raise ValueError(
                f"soc_initial {soc_initial!r} must lie in the SOC window "
                f"[{pt.soc_min}, {pt.soc_max}] (low <= high)"
            )
        self.soc_range = (lo, hi)
        t0 = pt.t0_c if t_gen_initial_c is None else float(t_gen_initial_c)
        if not (math.isfinite(t0) and pt.t0_c <= t0 <= pt.t_gen_max_c):
            raise ValueError(
                f"t_gen_initial_c must lie in [T0, T_gen,max] = "
                f"[{pt.t0_c}, {pt.t_gen_max_c}] C, got {t_gen_initial_c!r}"
            )
        self.t_gen_initial_c = t0

        hz = tuple(preview_horizons_s)
        if not hz or any(
            not (isinstance(h, int | float) and math.isfinite(h) and h >= 1 and h == int(h))
            for h in hz
        ):
            raise ValueError(
                f"preview_horizons_s must be a non-empty list of whole seconds >= 1, got "
                f"{preview_horizons_s!r}"
            )
        self.preview_horizons_s = tuple(int(h) for h in hz)

        scale = REWARD_SCALE[objective] if reward_scale is None else reward_scale
        if not (isinstance(scale, int | float) and math.isfinite(scale) and scale > 0.0):
            raise ValueError(f"reward_scale must be a finite number > 0, got {reward_scale!r}")
        self.reward_scale = float(scale)
        weights = dict(DEFAULT_WEIGHTS)
        for key, val in (reward_weights or {}).items():
            if key not in DEFAULT_WEIGHTS:
                raise ValueError(f"unknown reward weight {key!r}; expected {tuple(weights)}")
            if not (isinstance(val, int | float) and math.isfinite(val)):
                raise ValueError(f"reward weight {key!r} must be a finite number, got {val!r}")
            weights[key] = float(val)
        self.reward_weights = weights

        # missions: demand and observation tables, concatenated
        if aux_power_kw is not None and not (
            isinstance(aux_power_kw, int | float) and math.isfinite(aux_power_kw)
            and aux_power_kw >= 0
        ):  # fmt: skip
            raise ValueError(f"aux_power_kw must be a finite number >= 0, got {aux_power_kw!r}")
        names, p_reqs, mobs, offsets, steps = [], [], [], [], []
        off = 0
        for m in _as_mission_list(missions):
            name, p_req, speed, grade = load_demand(m, pt.cfg, aux_power_kw)
            _check_bounds(name, p_req, speed, grade)
            names.append(name)
            p_reqs.append(np.append(p_req, 0.0))  # row N: the end of the mission
            mobs.append(mission_observations(p_req, speed, grade, self.preview_horizons_s))
            offsets.append(off)
            steps.append(p_req.size)
            off += p_req.size + 1
        self.mission_names = tuple(names)
        self.mission_offsets = np.array(offsets, np.int64)
        self.mission_steps = np.array(steps, np.int64)
        self.p_req_all = np.ascontiguousarray(np.concatenate(p_reqs))
        self.mobs_all = np.ascontiguousarray(np.concatenate(mobs))

        self.soc_correction = SocCorrection.from_powertrain(pt)
        self.cs = self.soc_correction.params
        self.cum_tab = self.soc_correction.cum_ocv_v
        if not np.array_equal(self.soc_correction.ocv_table_v, pt.ocv_table_v):
            raise RuntimeError("SOC correction and powertrain disagree on the OCV table")
        t_lo = pt.t0_c
        self.ep = np.array(
            [1.0, self.reward_scale, weights["cost"], weights["soc"], weights["terminal"],
             pt.soc_max - pt.soc_min, t_lo, pt.t_gen_max_c + T_GEN_MARGIN_K - t_lo]
        )  # fmt: skip
        self.kernel_args = (
            pt._bp, pt.ocv_table_v, pt.r0_table_ohm, pt._gp, pt._tp, pt._tables, pt._coeffs,
            pt._use_poly, pt._cost_row, self.ep, self.cs, self.cum_tab,
        )  # fmt: skip
        self.n_obs = 2 + self.mobs_all.shape[1]
        low = np.zeros(self.n_obs, np.float32)
        low[2 : 3 + len(self.preview_horizons_s)] = -1.0
        low[-2] = -1.0  # grade
        self.observation_space = spaces.Box(low, np.ones(self.n_obs, np.float32), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)

    # -- per-episode draws (the same calls, in the same order, for every environment) ----
    def draw_start(self, rng: np.random.Generator, row: np.ndarray) -> None:
        """Fill one state row for a new episode: mission drawn, then the initial SOC."""
        i = int(rng.integers(len(self.mission_names))) if len(self.mission_names) > 1 else 0
        lo, hi = self.soc_range
        soc0 = float(rng.uniform(lo, hi)) if hi > lo else lo
        row[:] = (soc0, self.t_gen_initial_c, 0.0, soc0, 0.0, 0.0,
                  self.mission_offsets[i], self.mission_steps[i])  # fmt: skip

    def step(self, st, cmd, cmd_is_p_batt: bool, skip, out, obs) -> None:
        _step_batch(
            st, cmd, cmd_is_p_batt, skip, self.p_req_all, self.mobs_all, *self.kernel_args[:9],
            self.ep, self.cs, self.cum_tab, out, obs,
        )  # fmt: skip

    def observe(self, st, obs) -> None:
        _observe_batch(st, self.mobs_all, self.ep, obs)


def check_action(action) -> float:
    """The action as a float in [-1, 1]; NaN, infinite or out-of-range values raise."""
    try:
        a = float(action[0]) if np.ndim(action) > 0 and np.size(action) == 1 else float(action)
    except (TypeError, ValueError):
        raise ValueError(f"action must be one number in [-1, 1], got {action!r}") from None
    if not math.isfinite(a):
        raise ValueError(f"action must be finite, got {a}")
    if a < -1.0 - ACTION_TOL or a > 1.0 + ACTION_TOL:
        raise ValueError(f"action {a} is outside the action space [-1, 1]")
    return min(max(a, -1.0), 1.0)


class ExergyHEVEnv(gym.Env):
    r"""Energy management of the series hybrid M-ATV over a driving mission.

    ## Description

    A series hybrid electric truck (260 kW diesel, 268 kW induction generator, 10.9 kWh
    NMC battery, four in-hub motors) follows a mission; the agent splits the electrical
    demand P_req of each 1 s step between the genset and the battery
    (P_req = P_gen + P_batt, Eq. 1). The genset runs on the optimal operating line of the
    chosen objective, so the running cost is the minimum fuel rate, genset exergy
    destruction or genset heat exergy at that P_gen (paper §3). The model is
    :class:`~exms_gym.powertrain.Powertrain`, the one the DP solves.

    ## Action Space

    ``Box(-1, 1, (1,), float32)``: the genset power command

    | Num | Action | Min | Max | Unit |
    |-----|--------|-----|-----|------|
    | 0 | P_gen = P_gen,min + (a + 1)/2 · (P_gen,max − P_gen,min) | -1 | 1 | - |

    The battery supplies P_batt = P_req − P_gen. If the command cannot be met (cell
    current, Eq. 5 solvable, SOC window, P_gen range, T_gen,next ≤ T_gen,max), the
    nearest feasible command is applied; ``info["constraint"]`` names the active
    constraint and ``info["p_gen_clip_w"]``, ``info["p_batt_clip_w"]`` say by how much
    (W). When no command meets them all (``info["sustainable"] == 0``), the command of
    least total violation (W) is applied. During regeneration the mechanical brakes take
    what neither the genset at P_gen,min nor the battery can absorb. NaN, infinite or
    out-of-range actions raise ``ValueError``. To replay a P_batt sequence (e.g. the
    DP's), call ``env.unwrapped.step_p_batt(p_batt_w)``; the equivalent action is
    ``a = 2 (P_req − P_batt − P_gen,min)/(P_gen,max − P_gen,min) − 1``.

    ## Observation Space

    ``Box(float32)`` of 6 + (number of horizons) values (9 with the default three
    horizons), each normalized by a declared bound and saturated at it:

    | Num | Observation | Normalization | Range | Unit |
    |-----|-------------|---------------|-------|------|
    | 0 | SOC | SOC | [0, 1] | - |
    | 1 | T_gen | (T_gen − T0)/(T_gen,max + 20 K − T0) | [0, 1] | °C |
    | 2 | P_req of this step | P_req / 500 kW | [-1, 1] | W |
    | 3.. | mean P_req over the next h s (``preview_horizons_s``) | / 500 kW | [-1, 1] | W |
    | -3 | speed | v / 40 m/s | [0, 1] | m/s |
    | -2 | grade | grade / 0.3 | [-1, 1] | - |
    | -1 | time remaining | (N − k)/N | [0, 1] | - |

    A mission whose P_req, speed or grade exceed these bounds is refused at ``make``.

    ## Rewards

    r_k = −w_cost · c_k Δt / s_J − w_soc · ((SOC_k+1 − SOC_0)/(SOC_max − SOC_min))²
          − [k = N−1] · w_terminal · ΔJ(SOC_N, SOC_0) / s_J

    with c_k the objective's running cost (kg/s or W), s_J the scale (``REWARD_SCALE``:
    0.01 kg for fuel, 1e5 J for exergy destruction, 5e4 J for heat exergy) and ΔJ the
    charge-sustaining equivalence of :mod:`exms_gym.soc_correction` (the electrochemical
    energy between SOC_N and SOC_0 at the genset's best cost per joule at T0). Default
    weights ``{"cost": 1, "soc": 0, "terminal": 1}``: the undiscounted return is then
    exactly −(cost + ΔJ)/s_J, minus the SOC-corrected cost used by the evaluation. Every
    term is in ``info`` (``reward_cost``, ``reward_soc``, ``reward_terminal``,
    ``soc_correction``) with fuel, the genset's exergy terms (magnitudes, W), SOC, T_gen,
    currents and powers; ``exergy_terms=True`` adds every exergy term of every component
    (paper signs) at the cost of speed.

    ## Starting State

    SOC_0 = ``soc_initial`` (or uniform over a range, drawn with ``np_random``),
    T_gen = T0 (``t_gen_initial_c``), at the start of the mission (drawn uniformly with
    ``np_random`` when several are given).

    ## Episode End

    1. Termination: the last step of the mission (k = N).
    2. Truncation: only by the ``TimeLimit`` wrapper (``max_episode_steps`` = 1800, the
       default mission's steps; pass a larger one to ``gymnasium.make`` for longer
       missions).

    ## Arguments

    * ``objective``: ``"fuel"`` (default), ``"exergy_destruction"`` or ``"heat_exergy"``.
    * ``missions``: a shipped name (default ``"munson-slope"``), a list of them drawn per
      episode, or a cycle CSV path.
    * ``aux_power_kw``: constant auxiliary load replacing the mission's own.
    * ``soc_initial``: 0.6 (default) or a (low, high) range; ``t_gen_initial_c``.
    * ``costs``: ``"poly"`` (default, §3.5) or ``"table"``.
    * ``preview_horizons_s``: (10, 30, 60) by default.
    * ``reward_scale``, ``reward_weights`` (keys ``cost``, ``soc``, ``terminal``).
    * ``exergy_terms``: add every component's exergy terms to ``info`` (slow).
    * ``render_mode``: ``None``, ``"rgb_array"`` (a dashboard) or ``"human"``.
    * ``powertrain``: a prebuilt :class:`Powertrain` of the same objective and costs.

    >>> import gymnasium as gym, exms_gym
    >>> env = gym.make("ExergyHEV-v0", objective="fuel")
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, env.action_space
    ((9,), Box(-1.0, 1.0, (1,), float32))
    >>> obs, reward, terminated, truncated, info = env.step(np.array([0.0], np.float32))
    >>> round(float(obs[0]), 4) >= 0.4, terminated, info["constraint"] in CONSTRAINT_NAMES
    (True, False, True)

    ## Version History

    * v0: first version.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 30}

    def __init__(self, render_mode: str | None = None, exergy_terms: bool = False, **kwargs):
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"unknown render_mode {render_mode!r}; expected None, 'human' or "
                             "'rgb_array'")  # fmt: skip
        self.core = EnvCore(**kwargs)
        self.pt = self.core.pt
        self.observation_space = self.core.observation_space
        self.action_space = self.core.action_space
        self.render_mode = render_mode
        self.exergy_terms = bool(exergy_terms)
        self._st = np.zeros((1, _N_STATE))
        self._cmd = np.zeros(1)
        self._skip = np.zeros(1, np.bool_)
        self._out = np.zeros((1, _N_OUT))
        self._obs = np.zeros((1, self.core.n_obs), np.float32)
        self._started = False
        self._dashboard = None
        if render_mode is not None:
            from exms_gym.render import Dashboard

            self._dashboard = Dashboard(self, human=render_mode == "human")

    # -- gymnasium API ------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.core.draw_start(self.np_random, self._st[0])
        self.core.observe(self._st, self._obs)
        self._started = True
        if self._dashboard is not None:
            self._dashboard.reset()
        return self._obs[0].copy(), self._start_info()

    def step(self, action):
        return self._advance(check_action(action), False)

    def step_p_batt(self, p_batt_w: float):
        """One step with the battery power P_batt (W) given instead of the action."""
        p = float(p_batt_w)
        if not math.isfinite(p):
            raise ValueError(f"p_batt_w must be finite, got {p}")
        return self._advance(p, True)

    def action_from_p_batt(self, p_batt_w: float) -> float:
        """The action whose P_gen command gives P_batt at this step (may exceed [-1, 1])."""
        pt = self.pt
        p_gen = self.p_req_w - float(p_batt_w)
        return 2.0 * (p_gen - pt.p_gen_min_w) / (pt.p_gen_max_w - pt.p_gen_min_w) - 1.0

    @property
    def p_req_w(self) -> float:
        """The demand of the coming step (W)."""
        st = self._st[0]
        return float(self.core.p_req_all[int(st[_S_OFF] + st[_S_K])])

    @property
    def mission_name(self) -> str:
        off = int(self._st[0, _S_OFF])
        return self.core.mission_names[int(np.searchsorted(self.core.mission_offsets, off))]

    def _advance(self, cmd: float, is_p_batt: bool):
        st = self._st
        if not self._started:
            raise RuntimeError("call reset() before step()")
        if st[0, _S_K] >= st[0, _S_N]:
            raise RuntimeError("the mission has ended; call reset()")
        prev = (st[0, _S_SOC], st[0, _S_T]) if self.exergy_terms else None
        self._cmd[0] = cmd
        self.core.step(st, self._cmd, is_p_batt, self._skip, self._out, self._obs)
        o = self._out[0]
        info = dict(zip(INFO_KEYS, o[1:].tolist(), strict=True))
        info["constraint"] = CONSTRAINT_NAMES[int(o[22])]
        terminated = bool(st[0, _S_K] >= st[0, _S_N])
        if prev is not None:
            res = self.pt.step(prev[0], prev[1], info["p_batt_w"], info["p_req_w"], terms=True)
            info.update({k: float(v) for k, v in res.terms.items()})
        if self._dashboard is not None:
            self._dashboard.record(info)
        return self._obs[0].copy(), float(o[_REWARD]), terminated, False, info

    def _start_info(self) -> dict[str, Any]:
        st = self._st[0]
        return {"mission": self.mission_name, "soc": float(st[_S_SOC]),
                "t_gen_c": float(st[_S_T]), "soc_initial": float(st[_S_SOC0])}  # fmt: skip

    def render(self):
        if self._dashboard is None:
            return None
        return self._dashboard.draw()

    def close(self):
        if self._dashboard is not None:
            self._dashboard.close()
            self._dashboard = None
