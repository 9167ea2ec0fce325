"""The powertrain's element functions, compiled once: every equation of one step lives here.

This module is the one home of the step physics that the DP (whole grids), the
environment (one state or a batch) and the policies (candidate commands) evaluate:

Equation | function
--- | ---
Eq. (1), the power balance P_req = P_gen + P_batt (+ brakes) | :func:`generator_power`
the brake rule (brakes take the regeneration that neither the genset at P_gen,min nor the battery absorbs) | :func:`generator_power`
Eq. (5), the pack's zero-order ECM, P_batt = V_oc·I − R0·I², and its inverse | :func:`pack_power`, :func:`pack_current`
Eq. (17), SOC_{k+1} = SOC_k − I·Δt/Q_batt | :func:`soc_step`
Eq. (17), T_{k+1} = T_k + Δt·(h·(T0 − T_k) + P_loss,gen)/C_gen | :func:`t_gen_step`
Eq. (18), the constraints and their reason codes | :func:`battery_reason`, :func:`p_gen_reason`, :func:`t_gen_reason`
Eq. (18) solved for P_batt: the bounds at one state | :func:`p_batt_bounds`

Parameters and results are named tuples (:class:`BatteryParams`, :class:`GensetParams`,
:class:`BatteryOut`, :class:`GensetOut`, :class:`StepOut`) that numba compiles as
structures; :class:`~exms_gym.powertrain.Powertrain` builds the parameters from the
vehicle config and the genset maps (``Powertrain.kernel_params``) and is the numpy API over
these functions. The reason codes are :class:`~exms_gym.reasons.Reason`'s.

Two layers: the *core* functions take physical values already interpolated (V_oc, R0,
P_loss,gen), so that a stage model with tables of its own (the exported problem of
``dp_benchmark``) runs the same equations; the *element* functions interpolate the
powertrain's uniform tables and call the cores.
"""

from __future__ import annotations

from math import sqrt
from typing import NamedTuple

import numba as nb
import numpy as np

from exms_gym.reasons import Reason

__all__ = [
    "BatteryOut",
    "BatteryParams",
    "GensetOut",
    "GensetParams",
    "StepOut",
    "battery_core",
    "battery_core_grid",
    "battery_elem",
    "battery_grid",
    "battery_reason",
    "bilinear_uniform",
    "genset_elem",
    "genset_grid",
    "generator_power",
    "generator_power_grid",
    "interp_uniform",
    "p_batt_bounds",
    "p_gen_reason",
    "pack_current",
    "pack_power",
    "soc_step",
    "step_elem",
    "step_grid",
    "step_packed",
    "t_gen_reason",
    "t_gen_step",
    "thermal_core_grid",
]

# reason codes as compile-time integers
OK = int(Reason.OK)
CELL_CURRENT = int(Reason.CELL_CURRENT)
BATTERY_POWER = int(Reason.BATTERY_POWER)
SOC_LOW = int(Reason.SOC_LOW)
SOC_HIGH = int(Reason.SOC_HIGH)
P_GEN_LOW = int(Reason.P_GEN_LOW)
P_GEN_HIGH = int(Reason.P_GEN_HIGH)
P_ENG_HIGH = int(Reason.P_ENG_HIGH)
T_GEN_HIGH = int(Reason.T_GEN_HIGH)

#: relative tolerance of the current and SOC limits, absolute (K) of the T_gen limit
EPS = 1e-9
#: tolerance of the P_gen limits (W)
P_TOL_W = 1e-6


class BatteryParams(NamedTuple):
    """The pack as the kernels see it (SI). OCV and R0 tabulated on a uniform SOC axis."""

    soc_tab0: float  # first SOC of the tables
    soc_dx: float  # SOC step of the tables
    ocv_tab: np.ndarray  # pack open-circuit voltage [V]
    r0_tab: np.ndarray  # pack ohmic resistance [ohm]
    q_c: float  # pack capacity [C]
    n_par: float  # cells in parallel
    i_cell_min_a: float  # cell current limits [A] (charge negative)
    i_cell_max_a: float
    soc_min: float
    soc_max: float


class GensetParams(NamedTuple):
    """The genset on its operating line as the kernels see it (SI, T in °C)."""

    p_tab0_w: float  # first P_gen of the tables
    p_dx_w: float  # P_gen step of the tables
    t_node0_c: float  # first node temperature
    t_node_dx_c: float  # node temperature step
    # [7, n_T, n_P]: fuel [kg/s], |X_dest| [W], |X_heat| [W], P_loss,gen [W], speed [rpm],
    # engine torque [N·m] and the objective's running cost, along its operating line
    tables: np.ndarray
    coeffs: np.ndarray  # [n_T, degree + 1], running-cost polynomials, lowest power first
    poly_center_w: float  # polynomial variable x = (P_gen − center)/half_width
    poly_half_width_w: float
    use_poly: bool  # running cost from the polynomials (True) or the table row (False)
    cost_row: int  # the table row of the objective's running cost
    t_amb_c: float  # T0, the ambient of the generator's heat transfer
    h_w_per_k: float  # generator heat-transfer coefficient
    c_j_per_k: float  # generator thermal capacity
    t_max_c: float  # T_gen,max
    p_gen_min_w: float
    p_gen_max_w: float  # the engine's limit along the line
    p_gen_rated_w: float  # the generator's rating


class BatteryOut(NamedTuple):
    soc_next: float
    i_batt_a: float
    i_cell_a: float
    reason: int


class GensetOut(NamedTuple):
    t_gen_next_c: float
    cost: float
    fuel_kg_s: float
    x_dest_genset_w: float
    x_heat_genset_w: float
    p_loss_gen_w: float
    speed_eng_rpm: float
    torque_eng_nm: float
    reason: int


class StepOut(NamedTuple):
    soc_next: float
    t_gen_next_c: float
    p_gen_w: float
    p_brake_w: float
    cost: float
    fuel_kg_s: float
    x_dest_genset_w: float
    x_heat_genset_w: float
    p_loss_gen_w: float
    speed_eng_rpm: float
    torque_eng_nm: float
    i_batt_a: float
    i_cell_a: float
    reason: int


# --- interpolation on uniform axes -------------------------------------------------------
@nb.njit(cache=True, inline="always")
def uniform_cell(x, x0, dx, n):
    """Index and weight of ``x`` on a uniform axis of ``n`` points, clamped to its ends."""
    f = (x - x0) / dx
    if f <= 0.0:
        return 0, 0.0
    if f >= n - 1:
        return n - 2, 1.0
    i = int(f)
    return i, f - i


@nb.njit(cache=True, inline="always")
def interp_uniform(x, x0, dx, table):
    i, w = uniform_cell(x, x0, dx, table.size)
    return table[i] * (1.0 - w) + table[i + 1] * w


@nb.njit(cache=True, inline="always")
def blend(table, it, wt, ip, wp):
    lo = table[it, ip] * (1.0 - wp) + table[it, ip + 1] * wp
    hi = table[it + 1, ip] * (1.0 - wp) + table[it + 1, ip + 1] * wp
    return lo * (1.0 - wt) + hi * wt


@nb.njit(cache=True, inline="always")
def bilinear_uniform(t_c, p_w, gp, table):
    """``table`` [n_T, n_P] at (T_gen, P_gen), linear in each, clamped."""
    ip, wp = uniform_cell(p_w, gp.p_tab0_w, gp.p_dx_w, table.shape[1])
    it, wt = uniform_cell(t_c, gp.t_node0_c, gp.t_node_dx_c, table.shape[0])
    return blend(table, it, wt, ip, wp)


@nb.njit(cache=True, inline="always")
def poly_cost(x, it, wt, coeffs):
    lo = 0.0
    hi = 0.0
    for k in range(coeffs.shape[1] - 1, -1, -1):
        lo = lo * x + coeffs[it, k]
        hi = hi * x + coeffs[it + 1, k]
    return lo * (1.0 - wt) + hi * wt


# --- the battery (Eqs. 5, 17, 18) --------------------------------------------------------
@nb.njit(cache=True, inline="always")
def pack_power(ocv, r0, i):
    """Eq. (5): the pack's terminal power at current ``i`` (discharge positive)."""
    return ocv * i - r0 * i * i


@nb.njit(cache=True, inline="always")
def pack_current(ocv, r0, p_batt):
    """Eq. (5) solved for the current: the root of V_oc·I − R0·I² = P_batt on the
    discharge-efficient branch, and whether it exists (P_batt ≤ V_oc²/(4·R0))."""
    disc = ocv * ocv - 4.0 * r0 * p_batt
    solvable = disc >= 0.0
    if not solvable:
        disc = 0.0
    return (ocv - sqrt(disc)) / (2.0 * r0), solvable


@nb.njit(cache=True, inline="always")
def soc_step(soc, i_batt, dt, q_c):
    """Eq. (17), SOC: explicit Euler of dSOC/dt = −I/Q_batt."""
    return soc - i_batt * dt / q_c


@nb.njit(cache=True, inline="always")
def battery_reason(solvable, i_cell, soc_next, i_cell_min, i_cell_max, soc_min, soc_max):
    """Eq. (18), battery side: the first binding constraint (``OK`` when none binds)."""
    if not solvable:
        return BATTERY_POWER
    if i_cell > i_cell_max * (1.0 + EPS) or i_cell < i_cell_min * (1.0 + EPS):
        return CELL_CURRENT
    if soc_next < soc_min - EPS:
        return SOC_LOW
    if soc_next > soc_max + EPS:
        return SOC_HIGH
    return OK


@nb.njit(cache=True, inline="always")
def battery_core(soc, ocv, r0, p_batt, dt, q_c, n_par, i_cell_min, i_cell_max, soc_min, soc_max):
    """One battery step at given V_oc and R0: (SOC', I_batt, I_cell, reason)."""
    i_batt, solvable = pack_current(ocv, r0, p_batt)
    i_cell = i_batt / n_par
    soc_next = soc_step(soc, i_batt, dt, q_c)
    reason = battery_reason(solvable, i_cell, soc_next, i_cell_min, i_cell_max, soc_min, soc_max)
    return BatteryOut(soc_next, i_batt, i_cell, reason)


@nb.njit(cache=True, inline="always")
def battery_elem(soc, p_batt, dt, bp):
    """One battery step of the pack ``bp`` (OCV and R0 read from its tables)."""
    ocv = interp_uniform(soc, bp.soc_tab0, bp.soc_dx, bp.ocv_tab)
    r0 = interp_uniform(soc, bp.soc_tab0, bp.soc_dx, bp.r0_tab)
    return battery_core(soc, ocv, r0, p_batt, dt, bp.q_c, bp.n_par, bp.i_cell_min_a,
                        bp.i_cell_max_a, bp.soc_min, bp.soc_max)  # fmt: skip


# --- the genset (Eqs. 1, 17, 18) ---------------------------------------------------------
@nb.njit(cache=True, inline="always")
def generator_power(p_req, p_batt, p_gen_min):
    """Eq. (1) and the brake rule: (P_gen, P_brake).

    P_gen = P_req − P_batt; when that falls below P_gen,min during regeneration
    (P_req < 0), the mechanical brakes dissipate the surplus, at most the regenerative
    power −P_req, so that the genset stays at P_gen,min.
    """
    p_gen = p_req - p_batt
    regen = -p_req if p_req < 0.0 else 0.0
    brake = p_gen_min - p_gen
    if brake < 0.0:
        brake = 0.0
    if brake > regen:
        brake = regen
    return p_gen + brake, brake


@nb.njit(cache=True, inline="always")
def p_gen_reason(p_gen, p_gen_min, p_gen_max, p_gen_rated):
    """Eq. (18), genset power: below P_gen,min, above the generator's rating, or above
    what the engine delivers along the line."""
    if p_gen < p_gen_min - P_TOL_W:
        return P_GEN_LOW
    if p_gen > p_gen_rated + P_TOL_W:
        return P_GEN_HIGH
    if p_gen > p_gen_max + P_TOL_W:
        return P_ENG_HIGH
    return OK


@nb.njit(cache=True, inline="always")
def t_gen_step(t_c, p_loss, dt, h, c, t_amb):
    """Eq. (17), T_gen: explicit Euler of C_gen·dT/dt = h·(T0 − T) + P_loss,gen."""
    return t_c + dt * (h * (t_amb - t_c) + p_loss) / c


@nb.njit(cache=True, inline="always")
def t_gen_reason(t_next, t_max):
    """Eq. (18), generator temperature."""
    return T_GEN_HIGH if t_next > t_max + EPS else OK


@nb.njit(cache=True, inline="always")
def genset_elem(t_c, p_gen, dt, gp):
    """One genset step at generator power ``p_gen`` on the operating line of ``gp``."""
    reason = p_gen_reason(p_gen, gp.p_gen_min_w, gp.p_gen_max_w, gp.p_gen_rated_w)
    p = min(max(p_gen, gp.p_gen_min_w), gp.p_gen_max_w)
    tables = gp.tables
    ip, wp = uniform_cell(p, gp.p_tab0_w, gp.p_dx_w, tables.shape[2])
    it, wt = uniform_cell(t_c, gp.t_node0_c, gp.t_node_dx_c, tables.shape[1])
    fuel = blend(tables[0], it, wt, ip, wp)
    x_dest = blend(tables[1], it, wt, ip, wp)
    x_heat = blend(tables[2], it, wt, ip, wp)
    loss = blend(tables[3], it, wt, ip, wp)
    speed = blend(tables[4], it, wt, ip, wp)
    torque = blend(tables[5], it, wt, ip, wp)
    if gp.use_poly:
        x = (p - gp.poly_center_w) / gp.poly_half_width_w
        cost = poly_cost(x, it, wt, gp.coeffs)
    else:
        cost = blend(tables[gp.cost_row], it, wt, ip, wp)
    t_next = t_gen_step(t_c, loss, dt, gp.h_w_per_k, gp.c_j_per_k, gp.t_amb_c)
    if reason == OK:
        reason = t_gen_reason(t_next, gp.t_max_c)
    return GensetOut(t_next, cost, fuel, x_dest, x_heat, loss, speed, torque, reason)


# --- one whole step ----------------------------------------------------------------------
@nb.njit(cache=True, inline="always")
def step_elem(soc, t_c, p_batt, p_req, dt, bp, gp):
    """One step of Eq. (17) at one point: the battery first, then the genset."""
    b = battery_elem(soc, p_batt, dt, bp)
    p_gen, brake = generator_power(p_req, p_batt, gp.p_gen_min_w)
    g = genset_elem(t_c, p_gen, dt, gp)
    reason = b.reason if b.reason != OK else g.reason
    return StepOut(b.soc_next, g.t_gen_next_c, p_gen, brake, g.cost, g.fuel_kg_s,
                   g.x_dest_genset_w, g.x_heat_genset_w, g.p_loss_gen_w, g.speed_eng_rpm,
                   g.torque_eng_nm, b.i_batt_a, b.i_cell_a, reason)  # fmt: skip


@nb.njit(cache=True)
def step_packed(soc, t_c, p_batt, p_req, dt, bp_t, gp_t):
    """:func:`step_elem` with the parameters as plain tuples (``tuple(bp)``,
    ``tuple(gp)``): numba types a plain tuple at the call several times faster than a
    named one, which matters for one point at a time; the names are restored inside."""
    return step_elem(soc, t_c, p_batt, p_req, dt, BatteryParams(*bp_t), GensetParams(*gp_t))


@nb.njit(cache=True)
def p_batt_bounds(soc, t_c, p_req, dt, bp, gp, lo_v, lo_c, hi_v, hi_c):
    """Eq. (18) solved for P_batt at one state: lower bounds in ``lo_v`` (their reason
    codes in ``lo_c``), upper bounds in ``hi_v`` (``hi_c``).

    Upper: the discharge current (or the peak of Eq. 5 when that comes first), SOC' ≥
    SOC_min, P_gen ≥ P_gen,min (plus what the brakes absorb in regeneration). Lower: the
    charge current, SOC' ≤ SOC_max, P_gen ≤ P_gen,max, T_gen' ≤ T_gen,max (the generator's
    losses rise with P_gen along the line, so the largest admissible P_gen is found on
    the loss table; already too hot at P_gen,min gives a bound past P_gen,min by the
    excess loss in W).
    """
    ocv = interp_uniform(soc, bp.soc_tab0, bp.soc_dx, bp.ocv_tab)
    r0 = interp_uniform(soc, bp.soc_tab0, bp.soc_dx, bp.r0_tab)
    i_peak = ocv / (2.0 * r0)
    i_max = bp.i_cell_max_a * bp.n_par
    i_min = bp.i_cell_min_a * bp.n_par
    if i_max < i_peak:
        hi_v[0] = pack_power(ocv, r0, i_max)
        hi_c[0] = CELL_CURRENT
    else:
        hi_v[0] = pack_power(ocv, r0, i_peak)
        hi_c[0] = BATTERY_POWER
    i_soc = (soc - bp.soc_min) * bp.q_c / dt  # the current that lands on SOC_min
    hi_v[1] = pack_power(ocv, r0, min(i_soc, i_peak))
    hi_c[1] = SOC_LOW
    regen = -p_req if p_req < 0.0 else 0.0
    hi_v[2] = p_req - gp.p_gen_min_w + regen
    hi_c[2] = P_GEN_LOW
    lo_v[0] = pack_power(ocv, r0, i_min)
    lo_c[0] = CELL_CURRENT
    lo_v[1] = pack_power(ocv, r0, min((soc - bp.soc_max) * bp.q_c / dt, i_peak))
    lo_c[1] = SOC_HIGH
    lo_v[2] = p_req - gp.p_gen_max_w
    lo_c[2] = P_ENG_HIGH if gp.p_gen_max_w < gp.p_gen_rated_w else P_GEN_HIGH
    # the loss that keeps T_gen' at T_gen,max (Eq. 17 solved for P_loss)
    allow = (gp.t_max_c - t_c) * gp.c_j_per_k / dt - gp.h_w_per_k * (gp.t_amb_c - t_c)
    loss_tab = gp.tables[3]
    n_p = loss_tab.shape[1]
    p_t = np.inf
    if bilinear_uniform(t_c, gp.p_gen_max_w, gp, loss_tab) > allow:
        prev = bilinear_uniform(t_c, gp.p_tab0_w, gp, loss_tab)
        if prev > allow:
            p_t = gp.p_tab0_w - (prev - allow)
        else:
            for k in range(1, n_p):
                p_k = gp.p_tab0_w + k * gp.p_dx_w
                cur = bilinear_uniform(t_c, p_k, gp, loss_tab)
                if cur > allow:
                    p_t = p_k - gp.p_dx_w + (allow - prev) / (cur - prev) * gp.p_dx_w
                    break
                prev = cur
    lo_v[3] = p_req - p_t
    lo_c[3] = T_GEN_HIGH


# --- grids -------------------------------------------------------------------------------
@nb.njit(cache=True, inline="always")
def _put_battery(b, n, out, reason):
    out[0, n] = b.soc_next
    out[1, n] = b.i_batt_a
    out[2, n] = b.i_cell_a
    reason[n] = b.reason


@nb.njit(cache=True)
def battery_grid(soc, p_batt, dt, bp, out, reason):
    """:func:`battery_elem` over flat arrays; ``out`` [3, n] = SOC', I_batt, I_cell."""
    for n in range(soc.size):
        _put_battery(battery_elem(soc[n], p_batt[n], dt, bp), n, out, reason)


@nb.njit(cache=True)
def battery_core_grid(soc, ocv, r0, p_batt, dt, q_c, n_par, i_cell_min, i_cell_max, soc_min,
                      soc_max, out, reason):  # fmt: skip
    """:func:`battery_core` over flat arrays of (SOC, V_oc, R0, P_batt); ``out`` as
    :func:`battery_grid`'s."""
    for n in range(soc.size):
        b = battery_core(soc[n], ocv[n], r0[n], p_batt[n], dt, q_c, n_par, i_cell_min,
                         i_cell_max, soc_min, soc_max)  # fmt: skip
        _put_battery(b, n, out, reason)


@nb.njit(cache=True)
def generator_power_grid(p_req, p_batt, p_gen_min, p_gen, brake):
    """:func:`generator_power` over flat arrays."""
    for n in range(p_req.size):
        p_gen[n], brake[n] = generator_power(p_req[n], p_batt[n], p_gen_min)


@nb.njit(cache=True)
def genset_grid(t_c, p_gen, dt, gp, out, reason):
    """:func:`genset_elem` over flat arrays; ``out`` [8, n] in :class:`GensetOut` order."""
    for n in range(t_c.size):
        g = genset_elem(t_c[n], p_gen[n], dt, gp)
        out[0, n] = g.t_gen_next_c
        out[1, n] = g.cost
        out[2, n] = g.fuel_kg_s
        out[3, n] = g.x_dest_genset_w
        out[4, n] = g.x_heat_genset_w
        out[5, n] = g.p_loss_gen_w
        out[6, n] = g.speed_eng_rpm
        out[7, n] = g.torque_eng_nm
        reason[n] = g.reason


@nb.njit(cache=True)
def thermal_core_grid(t_c, p_gen, loss, dt, h, c, t_amb, t_max, p_gen_min, p_gen_max,
                      p_gen_rated, t_next, reason):  # fmt: skip
    """Eq. (17) for T_gen and Eq. (18) for P_gen and T_gen over flat arrays, at given
    generator losses (of the power clamped into [P_gen,min, P_gen,max])."""
    for n in range(t_c.size):
        r = p_gen_reason(p_gen[n], p_gen_min, p_gen_max, p_gen_rated)
        t_next[n] = t_gen_step(t_c[n], loss[n], dt, h, c, t_amb)
        if r == OK:
            r = t_gen_reason(t_next[n], t_max)
        reason[n] = r


@nb.njit(cache=True)
def step_grid(soc, t_c, p_batt, p_req, dt, bp, gp, out, reason):
    """:func:`step_elem` over flat arrays; ``out`` [13, n] in :class:`StepOut` order."""
    for n in range(soc.size):
        r = step_elem(soc[n], t_c[n], p_batt[n], p_req[n], dt, bp, gp)
        out[0, n] = r.soc_next
        out[1, n] = r.t_gen_next_c
        out[2, n] = r.p_gen_w
        out[3, n] = r.p_brake_w
        out[4, n] = r.cost
        out[5, n] = r.fuel_kg_s
        out[6, n] = r.x_dest_genset_w
        out[7, n] = r.x_heat_genset_w
        out[8, n] = r.p_loss_gen_w
        out[9, n] = r.speed_eng_rpm
        out[10, n] = r.torque_eng_nm
        out[11, n] = r.i_batt_a
        out[12, n] = r.i_cell_a
        reason[n] = r.reason
