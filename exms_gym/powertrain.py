"""The series-HEV powertrain, backward-facing: the numpy API over the kernels.

For arrays of state (SOC, T_gen), control P_batt and demand P_req (Eq. 1,
P_req = 4·P_mot,e + P_aux = P_gen + P_batt), :meth:`Powertrain.step` returns the next
state (Eq. 17, explicit Euler over ``dt_s``), the three running costs, the genset's
operating point on the objective's optimal operating line, and a feasibility mask with the
first binding constraint of Eq. (18) for every infeasible point
(:class:`~exms_gym.reasons.Reason`). With ``terms=True`` it also returns every exergy term
of the engine, the generator and the battery at those points.

The equations themselves live in :mod:`exms_gym.kernels`; this class builds their
parameters from the vehicle config and the genset maps (:attr:`Powertrain.kernel_params`,
the public way for the environment and the policies to call the kernels) and runs them
over arrays. The DP evaluates the two halves separately over whole grids —
:meth:`battery_step` on (SOC, P_batt), which does not depend on the stage, and
:meth:`genset_step` on (T_gen, P_gen) — and the environment calls the same element
functions compiled into its step kernel.

Battery electrical model (Eq. 5) on tables of the pack's OCV and R0 over SOC (uniform,
2,001 points, from :class:`~exms_gym.components.battery.BatteryPack` at its electrical
temperature); genset costs from the polynomials of §3.5 (``costs="poly"``, the paper's
choice) or the raw tables along the operating line (``costs="table"``), linear in T_gen
between node temperatures; generator losses for Eq. (17) from the table, bilinear.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from exms_gym import kernels as K
from exms_gym.actions import ActionMap
from exms_gym.checks import finite as _finite
from exms_gym.components.battery import BatteryPack
from exms_gym.config import load_vehicle_config
from exms_gym.maps import GensetMaps, add_objective, load_maps
from exms_gym.objectives import check_objective, cost_column, is_named
from exms_gym.profiles import config_of

__all__ = ["BatteryStep", "GensetStep", "KernelParams", "Powertrain", "StepResult"]


class KernelParams(NamedTuple):
    """What the compiled kernels of :mod:`exms_gym.kernels` need of a powertrain."""

    battery: K.BatteryParams
    genset: K.GensetParams

    def packed(self) -> tuple[tuple, tuple]:
        """The two structures as plain tuples, for the kernels called one point (or one
        environment step) at a time, which rebuild the names inside (see
        :func:`exms_gym.kernels.step_packed`)."""
        return tuple(self.battery), tuple(self.genset)


_N_SOC_TABLE = 2001


def _flat(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).ravel()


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
        cfg: the vehicle: a :class:`~exms_gym.config.VehicleConfig`, a
            :class:`~exms_gym.profiles.Vehicle`, a profile's name (``"m_atv-paper"``) or a
            vehicle YAML file (default: the M-ATV of ``configs/vehicle/m_atv.yaml``).
        objective: ``"fuel"``, ``"exergy_destruction"`` or ``"heat_exergy"``.
        costs: ``"poly"`` (polynomial fits, §3.5) or ``"table"`` (raw operating-line tables).
        maps: prebuilt genset maps (default: loaded from the cache, built if missing).
    """

    def __init__(
        self,
        cfg: Any = None,
        objective: str | Mapping[str, float] = "fuel",
        costs: str = "poly",
        maps: GensetMaps | None = None,
    ):
        self.cfg = config_of(cfg, "cfg") or load_vehicle_config()
        self.objective = check_objective(objective)
        if costs not in ("poly", "table"):
            raise ValueError(f"unknown costs {costs!r}; expected 'poly' or 'table'")
        self.costs = costs
        self.maps = maps or load_maps(self.cfg)
        if not is_named(self.objective):
            add_objective(self.maps, self.cfg, self.objective)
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
        battery = K.BatteryParams(
            soc_tab0=float(soc_tab[0]), soc_dx=float(soc_tab[1] - soc_tab[0]),
            ocv_tab=self.ocv_table_v, r0_tab=self.r0_table_ohm, q_c=float(b.capacity_c),
            n_par=n_par, i_cell_min_a=self.i_batt_min_a / n_par,
            i_cell_max_a=self.i_batt_max_a / n_par, soc_min=float(b.soc_min),
            soc_max=float(b.soc_max),
        )  # fmt: skip

        m = self.maps
        line = m.line(self.objective)
        tables = np.ascontiguousarray(
            np.stack(
                [line["fuel_kg_s"], line["x_dest_genset_w"], line["x_heat_genset_w"],
                 line["gen_p_loss_w"], line["speed_rpm"], line["eng_torque_nm"],
                 line[cost_column(self.objective)]]
            )
        )  # fmt: skip
        fit = m.fits[self.objective]
        g = self.cfg.generator
        genset = K.GensetParams(
            p_tab0_w=float(m.p_gen_w[0]), p_dx_w=float(m.p_gen_w[1] - m.p_gen_w[0]),
            t_node0_c=float(m.node_temp_c[0]),
            t_node_dx_c=float(m.node_temp_c[1] - m.node_temp_c[0]), tables=tables,
            coeffs=np.ascontiguousarray(fit.coeffs), poly_center_w=float(fit.center_w),
            poly_half_width_w=float(fit.half_width_w), use_poly=self.costs == "poly",
            cost_row=6, t_amb_c=float(self.t0_c),
            h_w_per_k=float(g.heat_transfer_coeff_w_per_k),
            c_j_per_k=float(g.thermal_capacity_j_per_k), t_max_c=float(g.t_max_c),
            p_gen_min_w=float(self.p_gen_min_w), p_gen_max_w=float(self.p_gen_max_w),
            p_gen_rated_w=float(self.p_gen_rated_w),
        )  # fmt: skip
        self._kernel_params = KernelParams(battery, genset)
        self._packed = self._kernel_params.packed()

    @property
    def action_map(self) -> ActionMap:
        """The environment's action map over this genset's command range."""
        return ActionMap(float(self.p_gen_min_w), float(self.p_gen_max_w))

    @property
    def kernel_params(self) -> KernelParams:
        """The parameters of the compiled kernels (:mod:`exms_gym.kernels`) for this
        powertrain: pass ``.battery`` and ``.genset`` to their element functions."""
        return self._kernel_params

    # -- battery side ----------------------------------------------------------------------
    def battery_power_limits_w(self, soc) -> tuple[np.ndarray, np.ndarray]:
        """Pack terminal power at the cell-current limits (charge negative)."""
        soc = _finite("soc", soc)
        ocv = np.interp(soc, self.soc_table, self.ocv_table_v)
        r0 = np.interp(soc, self.soc_table, self.r0_table_ohm)
        return K.pack_power(ocv, r0, self.i_batt_min_a), K.pack_power(ocv, r0, self.i_batt_max_a)

    def battery_step(self, soc, p_batt_w, dt_s: float = 1.0) -> BatteryStep:
        soc, p = np.broadcast_arrays(_finite("soc", soc), _finite("p_batt_w", p_batt_w))
        shape = soc.shape
        out = np.empty((3, soc.size))
        reason = np.empty(soc.size, np.int8)
        K.battery_grid(_flat(soc), _flat(p), float(dt_s), self._kernel_params.battery, out, reason)
        soc_next, i_batt, i_cell = (o.reshape(shape) for o in out)
        return BatteryStep(soc_next, i_batt, i_cell, reason.reshape(shape))

    # -- genset side -----------------------------------------------------------------------
    def generator_power_w(self, p_req_w, p_batt_w) -> tuple[np.ndarray, np.ndarray]:
        """P_gen from Eq. (1), and the brake power that absorbs a regenerative surplus."""
        p_req, p_batt = np.broadcast_arrays(
            _finite("p_req_w", p_req_w), _finite("p_batt_w", p_batt_w)
        )
        p_gen = np.empty(p_req.size)
        brake = np.empty(p_req.size)
        K.generator_power_grid(_flat(p_req), _flat(p_batt), float(self.p_gen_min_w), p_gen, brake)
        return p_gen.reshape(p_req.shape), brake.reshape(p_req.shape)

    def genset_step(self, t_gen_c, p_gen_w, dt_s: float = 1.0) -> GensetStep:
        t, p = np.broadcast_arrays(_finite("t_gen_c", t_gen_c), _finite("p_gen_w", p_gen_w))
        shape = t.shape
        out = np.empty((8, t.size))
        reason = np.empty(t.size, np.int8)
        K.genset_grid(_flat(t), _flat(p), float(dt_s), self._kernel_params.genset, out, reason)
        cols = dict(zip(K.GensetOut._fields[:8], (o.reshape(shape) for o in out), strict=True))
        return GensetStep(**cols, reason=reason.reshape(shape))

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
        shape = soc.shape
        out = np.empty((13, soc.size))
        reason = np.empty(soc.size, np.int8)
        kp = self._kernel_params
        K.step_grid(_flat(soc), _flat(t), _flat(pb), _flat(pr), float(dt_s), kp.battery,
                    kp.genset, out, reason)  # fmt: skip
        cols = dict(zip(K.StepOut._fields[:13], (o.reshape(shape) for o in out), strict=True))
        extra = (
            self.exergy_terms(soc, t, cols["p_gen_w"], cols["i_batt_a"], cols["speed_eng_rpm"],
                              t_batt_c)
            if terms else {}
        )  # fmt: skip
        return StepResult(**cols, reason=reason.reshape(shape), terms=extra)

    def step_scalar(
        self, soc: float, t_gen_c: float, p_batt_w: float, p_req_w: float, dt_s: float = 1.0
    ) -> K.StepOut:
        """:meth:`step` for one point, compiled (:func:`exms_gym.kernels.step_packed`)."""
        bp_t, gp_t = self._packed
        return K.step_packed(soc, t_gen_c, p_batt_w, p_req_w, dt_s, bp_t, gp_t)

    def exergy_terms(self, soc, t_gen_c, p_gen_w, i_batt_a, speed_eng_rpm, t_batt_c=None):
        """Every exergy term of engine, generator and battery at the given points.

        The genset is re-evaluated at the operating line's interpolated speed and the
        exact P_gen, so the terms are the component models' own numbers.
        """
        from exms_gym.components.genset import Genset

        if not hasattr(self, "_genset"):
            self._genset = Genset(self.cfg)
        p_gen = np.clip(p_gen_w, self.p_gen_min_w, self.p_gen_max_w)
        speed = np.asarray(speed_eng_rpm) * np.pi / 30.0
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
        poly = self._kernel_params.genset.use_poly
        cost = m.poly_cost(self.objective) if poly else m.cost_table(self.objective)
        return {
            "p_gen_table_w": m.p_gen_w.copy(),
            "node_temp_c": m.node_temp_c.copy(),
            "running_cost": np.asarray(cost, float),
            "gen_loss_w": m.line(self.objective)["gen_p_loss_w"].copy(),
            "cost_column": np.array(cost_column(self.objective)),
        }
