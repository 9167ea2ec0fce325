"""The series-HEV powertrain, backward-facing: one model for the DP and the environment.

For arrays of state (SOC, T_gen), control P_batt and demand P_req (Eq. 1,
P_req = 4·P_mot,e + P_aux = P_gen + P_batt), :meth:`Powertrain.step` returns the next
state (Eq. 17, explicit Euler over ``dt_s``), the three running costs, the genset's
operating point on the objective's optimal operating line, and a feasibility mask with the
first binding constraint of Eq. (18) for every infeasible point (:class:`Reason`). With
``terms=True`` it also returns every exergy term of the engine, the generator and the
battery at those points.

The DP evaluates the two halves separately over whole grids — :meth:`battery_step` on
(SOC, P_batt), which does not depend on the stage, and :meth:`genset_step` on
(T_gen, P_gen) — and the environment calls :meth:`step_scalar`, the same element
functions compiled for one point. Nothing else in the project re-implements the physics.

Battery electrical model (Eq. 5) on tables of the pack's OCV and R0 over SOC (uniform,
2,001 points, from :class:`~exms_gym.components.battery.BatteryPack` at its electrical
temperature); genset costs from the polynomials of §3.5 (``costs="poly"``, the paper's
choice) or the raw tables along the operating line (``costs="table"``), linear in T_gen
between node temperatures; generator losses for Eq. (17) from the table, bilinear.

Mechanical brakes: when P_req − P_batt falls below P_gen,min during regeneration, the
brakes dissipate the surplus (at most the regenerative power −P_req), so the genset stays
at P_gen,min; that is the paper's "the brakes take what the battery cannot absorb".
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum
from math import sqrt

import numba as nb
import numpy as np

from exms_gym.checks import finite as _finite
from exms_gym.components.battery import BatteryPack
from exms_gym.config import VehicleConfig, load_vehicle_config
from exms_gym.maps import COST_COLUMN, OBJECTIVES, GensetMaps, check_objective, load_maps

__all__ = ["OBJECTIVES", "Powertrain", "Reason", "BatteryStep", "GensetStep", "StepResult"]


class Reason(IntEnum):
    """Why a point is infeasible (0: feasible); the first binding constraint wins."""

    OK = 0
    CELL_CURRENT = 1
    BATTERY_POWER = 2
    SOC_LOW = 3
    SOC_HIGH = 4
    P_GEN_LOW = 5
    P_GEN_HIGH = 6
    P_ENG_HIGH = 7
    T_GEN_HIGH = 8


REASON_TEXT = {
    Reason.OK: "feasible",
    Reason.CELL_CURRENT: "cell current outside [I_cell,min, I_cell,max]",
    Reason.BATTERY_POWER: "battery power beyond what the pack can deliver (Eq. 5 has no root)",
    Reason.SOC_LOW: "SOC below SOC_min",
    Reason.SOC_HIGH: "SOC above SOC_max",
    Reason.P_GEN_LOW: "generator power below P_gen,min",
    Reason.P_GEN_HIGH: "generator power above P_gen,max",
    Reason.P_ENG_HIGH: "engine power above P_eng,max",
    Reason.T_GEN_HIGH: "generator temperature above T_gen,max",
}

_N_SOC_TABLE = 2001
_EPS = 1e-9


# --- element functions (numba), shared by the grid and the scalar paths ----------------
@nb.njit(cache=True, inline="always")
def _cell(x, x0, dx, n):
    """Index and weight of ``x`` on a uniform axis of ``n`` points, clamped to its ends."""
    f = (x - x0) / dx
    if f <= 0.0:
        return 0, 0.0
    if f >= n - 1:
        return n - 2, 1.0
    i = int(f)
    return i, f - i


@nb.njit(cache=True, inline="always")
def _interp_uniform(x, x0, dx, table):
    i, w = _cell(x, x0, dx, table.size)
    return table[i] * (1.0 - w) + table[i + 1] * w


@nb.njit(cache=True, inline="always")
def _battery_elem(soc, p_batt, dt, bp, ocv_tab, r0_tab):
    # bp: soc_tab0, soc_dx, q_c, n_par, i_cell_min, i_cell_max, soc_min, soc_max
    ocv = _interp_uniform(soc, bp[0], bp[1], ocv_tab)
    r0 = _interp_uniform(soc, bp[0], bp[1], r0_tab)
    disc = ocv * ocv - 4.0 * r0 * p_batt
    reason = 0
    if disc < 0.0:
        disc = 0.0
        reason = 2
    i_batt = (ocv - sqrt(disc)) / (2.0 * r0)
    i_cell = i_batt / bp[3]
    if reason == 0 and (i_cell > bp[5] * (1.0 + _EPS) or i_cell < bp[4] * (1.0 + _EPS)):
        reason = 1
    soc_next = soc - i_batt * dt / bp[2]
    if reason == 0:
        if soc_next < bp[6] - _EPS:
            reason = 3
        elif soc_next > bp[7] + _EPS:
            reason = 4
    return soc_next, i_batt, i_cell, reason


@nb.njit(cache=True, inline="always")
def _generator_power_elem(p_req, p_batt, p_gen_min):
    p_gen = p_req - p_batt
    regen = -p_req if p_req < 0.0 else 0.0
    brake = p_gen_min - p_gen
    if brake < 0.0:
        brake = 0.0
    if brake > regen:
        brake = regen
    return p_gen + brake, brake


@nb.njit(cache=True, inline="always")
def _blend(table, it, wt, ip, wp):
    lo = table[it, ip] * (1.0 - wp) + table[it, ip + 1] * wp
    hi = table[it + 1, ip] * (1.0 - wp) + table[it + 1, ip + 1] * wp
    return lo * (1.0 - wt) + hi * wt


@nb.njit(cache=True, inline="always")
def _bilinear(t_c, p, gp, table):
    # gp: p0, dp, n_p, t0c, dtc, n_t
    ip, wp = _cell(p, gp[0], gp[1], table.shape[1])
    it, wt = _cell(t_c, gp[3], gp[4], table.shape[0])
    return _blend(table, it, wt, ip, wp)


@nb.njit(cache=True, inline="always")
def _poly_cost(x, it, wt, coeffs):
    lo = 0.0
    hi = 0.0
    for k in range(coeffs.shape[1] - 1, -1, -1):
        lo = lo * x + coeffs[it, k]
        hi = hi * x + coeffs[it + 1, k]
    return lo * (1.0 - wt) + hi * wt


@nb.njit(cache=True, inline="always")
def _genset_elem(t_c, p_gen, dt, gp, tp, tables, coeffs, use_poly, cost_row):
    # gp: p0, dp, n_p, t0c, dtc, n_t ; tp: t_amb_c, h, c, t_max_c, p_gen_min, p_gen_max, p_rated
    # tables: [6, n_t, n_p] = fuel, x_dest, x_heat, loss, speed, torque
    reason = 0
    if p_gen < tp[4] - 1e-6:
        reason = 5
    elif p_gen > tp[6] + 1e-6:
        reason = 6
    elif p_gen > tp[5] + 1e-6:
        reason = 7
    p = min(max(p_gen, tp[4]), tp[5])
    ip, wp = _cell(p, gp[0], gp[1], tables.shape[2])
    it, wt = _cell(t_c, gp[3], gp[4], tables.shape[1])
    fuel = _blend(tables[0], it, wt, ip, wp)
    x_dest = _blend(tables[1], it, wt, ip, wp)
    x_heat = _blend(tables[2], it, wt, ip, wp)
    loss = _blend(tables[3], it, wt, ip, wp)
    speed = _blend(tables[4], it, wt, ip, wp)
    torque = _blend(tables[5], it, wt, ip, wp)
    if use_poly:
        cost = _poly_cost((p - gp[6]) / gp[7], it, wt, coeffs)
    else:
        cost = _blend(tables[cost_row], it, wt, ip, wp)
    t_next = t_c + dt * (tp[1] * (tp[0] - t_c) + loss) / tp[2]
    if reason == 0 and t_next > tp[3] + _EPS:
        reason = 8
    return t_next, cost, fuel, x_dest, x_heat, loss, speed, torque, reason


@nb.njit(cache=True)
def _battery_grid(soc, p_batt, dt, bp, ocv_tab, r0_tab, out, reason):
    for n in range(soc.size):
        s, i, ic, r = _battery_elem(soc[n], p_batt[n], dt, bp, ocv_tab, r0_tab)
        out[0, n] = s
        out[1, n] = i
        out[2, n] = ic
        reason[n] = r


@nb.njit(cache=True)
def _genset_grid(t_c, p_gen, dt, gp, tp, tables, coeffs, use_poly, cost_row, out, reason):
    for n in range(t_c.size):
        t1, c, f, xd, xh, loss, sp, tq, r = _genset_elem(
            t_c[n], p_gen[n], dt, gp, tp, tables, coeffs, use_poly, cost_row
        )
        out[0, n] = t1
        out[1, n] = c
        out[2, n] = f
        out[3, n] = xd
        out[4, n] = xh
        out[5, n] = loss
        out[6, n] = sp
        out[7, n] = tq
        reason[n] = r


@nb.njit(cache=True)
def _step_elem(
    soc, t_c, p_batt, p_req, dt, bp, ocv_tab, r0_tab, gp, tp, tables, coeffs, use_poly, cost_row
):
    soc_next, i_batt, i_cell, rb = _battery_elem(soc, p_batt, dt, bp, ocv_tab, r0_tab)
    p_gen, brake = _generator_power_elem(p_req, p_batt, tp[4])
    g = _genset_elem(t_c, p_gen, dt, gp, tp, tables, coeffs, use_poly, cost_row)
    reason = rb if rb != 0 else g[8]
    return (
        soc_next,
        g[0],
        p_gen,
        brake,
        g[1],
        g[2],
        g[3],
        g[4],
        g[5],
        g[6],
        g[7],
        i_batt,
        i_cell,
        reason,
    )


# --- results -----------------------------------------------------------------------------
@dataclass(frozen=True)
class BatteryStep:
    soc_next: np.ndarray
    i_batt_a: np.ndarray
    i_cell_a: np.ndarray
    reason: np.ndarray

    @property
    def feasible(self) -> np.ndarray:
        return self.reason == 0


@dataclass(frozen=True)
class GensetStep:
    t_gen_next_c: np.ndarray
    cost: np.ndarray
    fuel_kg_s: np.ndarray
    x_dest_genset_w: np.ndarray
    x_heat_genset_w: np.ndarray
    p_loss_gen_w: np.ndarray
    speed_eng_rpm: np.ndarray
    torque_eng_nm: np.ndarray
    reason: np.ndarray

    @property
    def feasible(self) -> np.ndarray:
        return self.reason == 0


_STEP_FIELDS = (
    "soc_next", "t_gen_next_c", "p_gen_w", "p_brake_w", "cost", "fuel_kg_s",
    "x_dest_genset_w", "x_heat_genset_w", "p_loss_gen_w", "speed_eng_rpm", "torque_eng_nm",
    "i_batt_a", "i_cell_a",
)  # fmt: skip


@dataclass(frozen=True)
class StepResult:
    soc_next: np.ndarray
    t_gen_next_c: np.ndarray
    p_gen_w: np.ndarray
    p_brake_w: np.ndarray
    cost: np.ndarray
    fuel_kg_s: np.ndarray
    x_dest_genset_w: np.ndarray
    x_heat_genset_w: np.ndarray
    p_loss_gen_w: np.ndarray
    speed_eng_rpm: np.ndarray
    torque_eng_nm: np.ndarray
    i_batt_a: np.ndarray
    i_cell_a: np.ndarray
    reason: np.ndarray
    terms: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def feasible(self) -> np.ndarray:
        return self.reason == 0


class Powertrain:
    """The series-HEV powertrain for one objective and one cost representation.

    Args:
        cfg: the vehicle (default: the M-ATV of ``configs/vehicle/m_atv.yaml``).
        objective: ``"fuel"``, ``"exergy_destruction"`` or ``"heat_exergy"``.
        costs: ``"poly"`` (polynomial fits, §3.5) or ``"table"`` (raw operating-line tables).
        maps: prebuilt genset maps (default: loaded from the cache, built if missing).
    """

    def __init__(
        self,
        cfg: VehicleConfig | None = None,
        objective: str = "fuel",
        costs: str = "poly",
        maps: GensetMaps | None = None,
    ):
        self.cfg = cfg or load_vehicle_config()
        self.objective = check_objective(objective)
        if costs not in ("poly", "table"):
            raise ValueError(f"unknown costs {costs!r}; expected 'poly' or 'table'")
        self.costs = costs
        self.maps = maps or load_maps(self.cfg)
        self.battery = BatteryPack(self.cfg.battery, self.cfg.reference)
        b = self.cfg.battery
        self.soc_min, self.soc_max = b.soc_min, b.soc_max
        self.soc_initial, self.soc_final_tolerance = b.soc_initial, b.soc_final_tolerance
        self.t0_c = self.cfg.reference.t0_c
        self.t_gen_max_c = self.cfg.generator.t_max_c
        self.p_gen_min_w = self.maps.p_gen_min_w
        self.p_gen_max_w = self.maps.p_gen_max_w
        self.p_gen_rated_w = self.cfg.generator.rated_power_w

        soc_tab = np.linspace(0.0, 1.0, _N_SOC_TABLE)
        self.soc_table = soc_tab
        self.ocv_table_v = np.asarray(self.battery.ocv_pack_v(soc_tab), float)
        self.r0_table_ohm = np.asarray(self.battery.r0_pack_ohm(soc_tab), float)
        i_min, i_max = self.battery.current_limits_a()
        self.i_batt_min_a, self.i_batt_max_a = float(i_min), float(i_max)
        n_par = float(b.n_parallel)
        self._bp = np.array(
            [soc_tab[0], soc_tab[1] - soc_tab[0], b.capacity_c, n_par,
             self.i_batt_min_a / n_par, self.i_batt_max_a / n_par, b.soc_min, b.soc_max]
        )  # fmt: skip

        m = self.maps
        line = m.line(self.objective)
        self._tables = np.ascontiguousarray(
            np.stack(
                [line["fuel_kg_s"], line["x_dest_genset_w"], line["x_heat_genset_w"],
                 line["gen_p_loss_w"], line["speed_rpm"], line["eng_torque_nm"]]
            )
        )  # fmt: skip
        self._cost_row = {"fuel": 0, "exergy_destruction": 1, "heat_exergy": 2}[self.objective]
        fit = m.fits[self.objective]
        self._coeffs = np.ascontiguousarray(fit.coeffs)
        self._gp = np.array(
            [m.p_gen_w[0], m.p_gen_w[1] - m.p_gen_w[0], m.p_gen_w.size, m.node_temp_c[0],
             m.node_temp_c[1] - m.node_temp_c[0], m.node_temp_c.size, fit.center_w,
             fit.half_width_w]
        )  # fmt: skip
        g = self.cfg.generator
        self._tp = np.array(
            [self.t0_c, g.heat_transfer_coeff_w_per_k, g.thermal_capacity_j_per_k, g.t_max_c,
             self.p_gen_min_w, self.p_gen_max_w, self.p_gen_rated_w]
        )  # fmt: skip
        self._use_poly = self.costs == "poly"

    # -- battery side ----------------------------------------------------------------------
    def battery_power_limits_w(self, soc) -> tuple[np.ndarray, np.ndarray]:
        """Pack terminal power at the cell-current limits (charge negative)."""
        soc = _finite("soc", soc)
        ocv = np.interp(soc, self.soc_table, self.ocv_table_v)
        r0 = np.interp(soc, self.soc_table, self.r0_table_ohm)
        p = lambda i: ocv * i - r0 * i * i  # noqa: E731
        return p(self.i_batt_min_a), p(self.i_batt_max_a)

    def battery_step(self, soc, p_batt_w, dt_s: float = 1.0) -> BatteryStep:
        soc, p = np.broadcast_arrays(_finite("soc", soc), _finite("p_batt_w", p_batt_w))
        shape = soc.shape
        out = np.empty((3, soc.size))
        reason = np.empty(soc.size, np.int8)
        _battery_grid(
            np.ascontiguousarray(soc).ravel(), np.ascontiguousarray(p).ravel(), float(dt_s),
            self._bp, self.ocv_table_v, self.r0_table_ohm, out, reason,
        )  # fmt: skip
        return BatteryStep(*(o.reshape(shape) for o in out), reason.reshape(shape))

    # -- genset side -----------------------------------------------------------------------
    def generator_power_w(self, p_req_w, p_batt_w) -> tuple[np.ndarray, np.ndarray]:
        """P_gen from Eq. (1), and the brake power that absorbs a regenerative surplus."""
        p_req = _finite("p_req_w", p_req_w)
        p_gen = p_req - _finite("p_batt_w", p_batt_w)
        brake = np.clip(self.p_gen_min_w - p_gen, 0.0, None)
        brake = np.minimum(brake, np.maximum(-p_req, 0.0))
        return p_gen + brake, brake

    def genset_step(self, t_gen_c, p_gen_w, dt_s: float = 1.0) -> GensetStep:
        t, p = np.broadcast_arrays(_finite("t_gen_c", t_gen_c), _finite("p_gen_w", p_gen_w))
        shape = t.shape
        out = np.empty((8, t.size))
        reason = np.empty(t.size, np.int8)
        _genset_grid(
            np.ascontiguousarray(t).ravel(), np.ascontiguousarray(p).ravel(), float(dt_s),
            self._gp, self._tp, self._tables, self._coeffs, self._use_poly, self._cost_row,
            out, reason,
        )  # fmt: skip
        return GensetStep(*(o.reshape(shape) for o in out), reason.reshape(shape))

    # -- both ------------------------------------------------------------------------------
    def step(
        self,
        soc,
        t_gen_c,
        p_batt_w,
        p_req_w,
        dt_s: float = 1.0,
        terms: bool = False,
        t_batt_c=None,
    ) -> StepResult:
        """One step of Eq. (17) for arrays that broadcast together."""
        soc, t, pb, pr = np.broadcast_arrays(
            _finite("soc", soc), _finite("t_gen_c", t_gen_c),
            _finite("p_batt_w", p_batt_w), _finite("p_req_w", p_req_w),
        )  # fmt: skip
        bat = self.battery_step(soc, pb, dt_s)
        p_gen, brake = self.generator_power_w(pr, pb)
        gen = self.genset_step(t, p_gen, dt_s)
        reason = np.where(bat.reason != 0, bat.reason, gen.reason).astype(np.int8)
        extra = self.exergy_terms(soc, t, p_gen, bat.i_batt_a, gen, t_batt_c) if terms else {}
        return StepResult(
            soc_next=bat.soc_next, t_gen_next_c=gen.t_gen_next_c, p_gen_w=p_gen,
            p_brake_w=brake, cost=gen.cost, fuel_kg_s=gen.fuel_kg_s,
            x_dest_genset_w=gen.x_dest_genset_w, x_heat_genset_w=gen.x_heat_genset_w,
            p_loss_gen_w=gen.p_loss_gen_w, speed_eng_rpm=gen.speed_eng_rpm,
            torque_eng_nm=gen.torque_eng_nm, i_batt_a=bat.i_batt_a, i_cell_a=bat.i_cell_a,
            reason=reason, terms=extra,
        )  # fmt: skip

    def step_scalar(
        self, soc: float, t_gen_c: float, p_batt_w: float, p_req_w: float, dt_s: float = 1.0
    ) -> tuple:
        """:meth:`step` for one point, compiled: a tuple in the order of ``STEP_FIELDS``
        followed by the reason code (the environment's hot path)."""
        return _step_elem(
            soc, t_gen_c, p_batt_w, p_req_w, dt_s, self._bp, self.ocv_table_v,
            self.r0_table_ohm, self._gp, self._tp, self._tables, self._coeffs,
            self._use_poly, self._cost_row,
        )  # fmt: skip

    STEP_FIELDS = _STEP_FIELDS

    def exergy_terms(self, soc, t_gen_c, p_gen_w, i_batt_a, gen: GensetStep, t_batt_c=None):
        """Every exergy term of engine, generator and battery at the given points.

        The genset is re-evaluated at the operating line's interpolated speed and the
        exact P_gen, so the terms are the component models' own numbers.
        """
        from exms_gym.components.genset import Genset

        if not hasattr(self, "_genset"):
            self._genset = Genset(self.cfg)
        p_gen = np.clip(p_gen_w, self.p_gen_min_w, self.p_gen_max_w)
        speed = np.asarray(gen.speed_eng_rpm) * np.pi / 30.0
        point = self._genset.at_electrical_power(speed, p_gen, np.asarray(t_gen_c) + 273.15)
        e, gx = point.engine, point.gen_exergy
        t_batt_k = (self.t0_c if t_batt_c is None else np.asarray(t_batt_c)) + 273.15
        bx = self.battery.exergy(soc, i_batt_a, t_batt_k)
        out = {
            "x_fuel_eng_w": e.x_fuel_w, "x_intake_eng_w": e.x_intake_w,
            "x_work_eng_w": e.x_work_w, "x_heat_eng_w": e.x_heat_w, "x_exh_eng_w": e.x_exh_w,
            "x_comb_eng_w": e.x_comb_w, "x_fric_eng_w": e.x_fric_w,
            "x_others_eng_w": e.x_others_w, "x_work_gen_w": gx["x_work_w"],
            "x_heat_gen_w": gx["x_heat_w"], "x_dest_gen_w": gx["x_dest_w"],
            "x_stored_gen_w": gx["x_stored_w"],
            "x_chem_batt_w": bx["x_chem_w"], "x_work_batt_w": bx["x_work_w"],
            "x_dest_batt_w": bx["x_dest_w"], "x_heat_batt_w": bx["x_heat_w"],
            "x_stored_batt_w": bx["x_stored_w"],
            "t_cyl_k": e.t_cyl_k, "t_exh_k": e.t_exh_k, "lambda": e.lambda_,
        }  # fmt: skip
        return {k: np.asarray(v, float) for k, v in out.items()}

    def cost_tables(self) -> dict[str, np.ndarray]:
        """The genset tables of this objective over (node temperature, P_gen), for export."""
        m = self.maps
        cost = m.poly_cost(self.objective) if self._use_poly else m.cost_table(self.objective)
        return {
            "p_gen_table_w": m.p_gen_w.copy(),
            "node_temp_c": m.node_temp_c.copy(),
            "running_cost": np.asarray(cost, float),
            "gen_loss_w": m.line(self.objective)["gen_p_loss_w"].copy(),
            "cost_column": np.array(COST_COLUMN[self.objective]),
        }
