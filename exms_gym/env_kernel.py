"""The compiled step of ``ExergyHEV-v0``, shared by the single and the vector environment.

:func:`step_batch` advances every row of a state array by one step: the command P_batt
is moved into the feasible interval of Eq. (18) at the present state
(:func:`exms_gym.kernels.p_batt_bounds`), the powertrain's step is taken
(:func:`exms_gym.kernels.step_elem`), and the reward, the ``info`` values and the
observation are written. One environment and a batch of them run the same arithmetic.

State columns (:data:`N_STATE`): SOC, T_gen [°C], step k, SOC_0, cumulative cost,
cumulative fuel [kg], the mission's row offset in the concatenated tables, its steps N.
Output columns: the total reward, then :data:`INFO_KEYS` in order.
"""

from __future__ import annotations

from typing import NamedTuple

import numba as nb
import numpy as np

from exms_gym.kernels import BatteryParams, GensetParams, p_batt_bounds, step_elem
from exms_gym.soc_correction import ocv_integral_elem

__all__ = [
    "INFO_KEYS",
    "N_OUT",
    "N_STATE",
    "OUT_REWARD",
    "S_FUEL",
    "S_K",
    "S_N",
    "S_OFF",
    "S_SOC",
    "S_SOC0",
    "S_T",
    "S_COST",
    "EnvParams",
    "observe_batch",
    "step_batch",
]

INFO_KEYS = (
    "reward_cost", "reward_soc", "reward_terminal", "cost", "cost_step", "fuel_kg_s",
    "x_dest_genset_w", "x_heat_genset_w", "p_loss_gen_w", "speed_eng_rpm", "torque_eng_nm",
    "p_req_w", "p_gen_cmd_w", "p_gen_w", "p_batt_cmd_w", "p_batt_w", "p_brake_w",
    "p_gen_clip_w", "p_batt_clip_w", "p_batt_lo_w", "p_batt_hi_w", "constraint_code",
    "sustainable", "reason", "soc", "t_gen_c", "i_batt_a", "i_cell_a", "soc_correction",
    "cum_cost", "cum_fuel_kg", "step",
)  # fmt: skip
N_OUT = len(INFO_KEYS) + 1  # + the total reward, stored first
OUT_REWARD = 0
OUT_CONSTRAINT = 1 + INFO_KEYS.index("constraint_code")

S_SOC, S_T, S_K, S_SOC0, S_COST, S_FUEL, S_OFF, S_N = range(8)
N_STATE = 8


class EnvParams(NamedTuple):
    """The environment's own constants in the kernel."""

    dt_s: float
    reward_scale: float  # s_J, the running cost over one step is divided by it
    w_cost: float
    w_soc: float
    w_terminal: float
    soc_span: float  # SOC_max − SOC_min, the normalization of the SOC term
    t_obs_lo_c: float  # the observation's T_gen normalization: (T − lo)/span
    t_obs_span_k: float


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
def _nearest_feasible(pb_cmd, lo_v, lo_c, hi_v, hi_c):
    """The P_batt applied for the command ``pb_cmd``, its constraint code and whether
    every constraint could be met (else the point of least total violation, W)."""
    j_lo = np.argmax(lo_v)
    j_hi = np.argmin(hi_v)
    lo = lo_v[j_lo]
    hi = hi_v[j_hi]
    if lo <= hi:
        if pb_cmd < lo:
            return lo, lo_c[j_lo], 1.0, lo, hi
        if pb_cmd > hi:
            return hi, hi_c[j_hi], 1.0, lo, hi
        return pb_cmd, 0, 1.0, lo, hi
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
    return pb, code, 0.0, lo, hi


@nb.njit(cache=True)
def step_batch(st, p_batt_cmd, skip, p_req_all, mobs_all, bp_t, gp_t, ep_t, cs, cum_tab, out, obs):
    """Advance every row of ``st`` not in ``skip`` by one step with the battery power
    command ``p_batt_cmd`` [W] (see the module docstring for the layouts).

    The parameters come as plain tuples of :class:`~exms_gym.kernels.BatteryParams`,
    :class:`~exms_gym.kernels.GensetParams` and :class:`EnvParams` (``tuple(p)``): numba
    types them at the call several times faster than named ones, which a single
    environment pays every step; their names are restored here."""
    bp = BatteryParams(*bp_t)
    gp = GensetParams(*gp_t)
    ep = EnvParams(*ep_t)
    lo_v = np.empty(4)
    hi_v = np.empty(3)
    lo_c = np.empty(4, np.int64)
    hi_c = np.empty(3, np.int64)
    dt = ep.dt_s
    n_mobs = mobs_all.shape[1]
    for e in range(st.shape[0]):
        if skip[e]:
            continue
        soc = st[e, S_SOC]
        t_c = st[e, S_T]
        k = int(st[e, S_K])
        n = int(st[e, S_N])
        p_req = p_req_all[int(st[e, S_OFF]) + k]
        pb_cmd = p_batt_cmd[e]
        p_batt_bounds(soc, t_c, p_req, dt, bp, gp, lo_v, lo_c, hi_v, hi_c)
        pb, code, sustainable, lo, hi = _nearest_feasible(pb_cmd, lo_v, lo_c, hi_v, hi_c)
        r = step_elem(soc, t_c, pb, p_req, dt, bp, gp)
        cost_step = r.cost * dt
        r_cost = -ep.w_cost * cost_step / ep.reward_scale
        dev = (r.soc_next - st[e, S_SOC0]) / ep.soc_span
        r_soc = -ep.w_soc * dev * dev
        corr = 0.0
        r_term = 0.0
        if k + 1 >= n:
            f0 = ocv_integral_elem(st[e, S_SOC0], cs[0], cs[1], bp.ocv_tab, cum_tab)
            f1 = ocv_integral_elem(r.soc_next, cs[0], cs[1], bp.ocv_tab, cum_tab)
            corr = cs[3] * cs[2] * (f0 - f1)
            r_term = -ep.w_terminal * corr / ep.reward_scale
        st[e, S_SOC] = r.soc_next
        st[e, S_T] = r.t_gen_next_c
        st[e, S_K] = k + 1
        st[e, S_COST] += cost_step
        st[e, S_FUEL] += r.fuel_kg_s * dt
        p_gen_cmd = p_req - pb_cmd
        o = out[e]
        o[OUT_REWARD] = r_cost + r_soc + r_term
        o[1] = r_cost
        o[2] = r_soc
        o[3] = r_term
        o[4] = r.cost
        o[5] = cost_step
        o[6] = r.fuel_kg_s
        o[7] = r.x_dest_genset_w
        o[8] = r.x_heat_genset_w
        o[9] = r.p_loss_gen_w
        o[10] = r.speed_eng_rpm
        o[11] = r.torque_eng_nm
        o[12] = p_req
        o[13] = p_gen_cmd
        o[14] = r.p_gen_w
        o[15] = pb_cmd
        o[16] = pb
        o[17] = r.p_brake_w
        o[18] = r.p_gen_w - p_gen_cmd
        o[19] = pb - pb_cmd
        o[20] = lo
        o[21] = hi
        o[22] = code
        o[23] = sustainable
        o[24] = r.reason
        o[25] = r.soc_next
        o[26] = r.t_gen_next_c
        o[27] = r.i_batt_a
        o[28] = r.i_cell_a
        o[29] = corr
        o[30] = st[e, S_COST]
        o[31] = st[e, S_FUEL]
        o[32] = k + 1
        _observe(st, e, mobs_all, ep, obs, n_mobs)


@nb.njit(cache=True, inline="always")
def _observe(st, e, mobs_all, ep, obs, n_mobs):
    obs[e, 0] = min(max(st[e, S_SOC], 0.0), 1.0)
    tn = (st[e, S_T] - ep.t_obs_lo_c) / ep.t_obs_span_k
    obs[e, 1] = min(max(tn, 0.0), 1.0)
    row = int(st[e, S_OFF]) + int(st[e, S_K])
    for j in range(n_mobs):
        obs[e, 2 + j] = mobs_all[row, j]


@nb.njit(cache=True)
def observe_batch(st, mobs_all, ep_t, obs):
    """Write the observation of every row of ``st`` (``ep_t``: ``tuple(EnvParams)``)."""
    ep = EnvParams(*ep_t)
    for e in range(st.shape[0]):
        _observe(st, e, mobs_all, ep, obs, mobs_all.shape[1])
