"""The DP problem as a stage model: what the solver needs to know about the physics.

A stage model splits one step of Eq. (17) into its two halves, the way the solver
tabulates them (docs/modelling.md §9):

- :meth:`~StageModel.soc_side` over (SOC, P_batt): next SOC and feasibility. It does
  not depend on the stage, so the solver computes it once.
- :meth:`~StageModel.temp_side` over (T_gen, P_batt) at stage k: P_gen from Eq. (1)
  with the demand P_req[k], next T_gen, running cost per second of the objective, and
  feasibility.

Two implementations: :class:`PowertrainStageModel` (a :class:`~exms_gym.powertrain.
Powertrain` and a demand profile: the normal path) and :class:`TableStageModel` (the
plain arrays of an exported problem file, linear interpolation in its tables: the
``--problem FILE`` path, and the synthetic problems of the tests).

Both run the equations of :mod:`exms_gym.kernels` (Eqs. 1, 5, 17, 18 and the brake rule);
they differ only in where V_oc, R0, the generator losses and the running cost come from.
Reason codes are :class:`exms_gym.reasons.Reason`'s.

Parameter | Unit | Default | Source
--- | --- | --- | ---
dt_s | s | 1.0 | paper §4 (1 s steps)
soc_initial | 1 | 0.6 | vehicle config (battery)
soc_final_tolerance | 1 | 0.001 | vehicle config (charge sustaining, docs/modelling.md §9)
t_gen_initial_c | °C | T0 = 25 | vehicle config (reference); generator starts cold
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from exms_gym import kernels as K
from exms_gym.objectives import cost_unit


class ProblemError(ValueError):
    """A DP problem that cannot be set up (bad arrays, inconsistent bounds)."""


@dataclass(frozen=True)
class SocSide:
    soc_next: np.ndarray
    reason: np.ndarray  # int8, 0 feasible


@dataclass(frozen=True)
class TempSide:
    t_next_c: np.ndarray
    cost: np.ndarray  # running cost per second, objective's SI unit
    reason: np.ndarray  # int8, 0 feasible


class StageModel(Protocol):
    """What the solver needs from the physics (see the module docstring)."""

    dt_s: float
    p_req_w: np.ndarray  # [n_stages]
    soc_min: float
    soc_max: float
    soc_initial: float
    soc_final_min: float
    soc_final_max: float
    t0_c: float
    t_gen_initial_c: float
    t_gen_max_c: float
    cost_unit: str

    @property
    def n_stages(self) -> int: ...

    def p_batt_range_w(self) -> tuple[float, float]: ...

    def soc_side(self, soc: np.ndarray, p_batt_w: np.ndarray) -> SocSide: ...

    def temp_side(self, k: int, t_gen_c: np.ndarray, p_batt_w: np.ndarray) -> TempSide: ...


def _check_demand(p_req_w: Any, dt_s: float) -> np.ndarray:
    p = np.asarray(p_req_w, dtype=np.float64)
    if p.ndim != 1 or p.size < 1:
        raise ProblemError(f"p_req_w must be a non-empty 1-D array, got shape {p.shape}")
    if not np.isfinite(p).all():
        bad = int(np.flatnonzero(~np.isfinite(p))[0])
        raise ProblemError(f"p_req_w holds a non-finite value at stage {bad}")
    if not (np.isfinite(dt_s) and dt_s > 0):
        raise ProblemError(f"dt_s must be positive, got {dt_s}")
    return p


def _check_window(m: Any) -> None:
    if not m.soc_min < m.soc_initial < m.soc_max:
        raise ProblemError(
            f"need soc_min < soc_initial < soc_max, got {m.soc_min}, {m.soc_initial}, {m.soc_max}"
        )
    if not m.soc_final_min <= m.soc_final_max:
        raise ProblemError(f"terminal window is empty: [{m.soc_final_min}, {m.soc_final_max}]")
    if m.soc_final_max < m.soc_min or m.soc_final_min > m.soc_max:
        raise ProblemError(
            f"terminal window [{m.soc_final_min}, {m.soc_final_max}] lies outside the SOC "
            f"window [{m.soc_min}, {m.soc_max}]"
        )
    if not m.t0_c <= m.t_gen_initial_c <= m.t_gen_max_c:
        raise ProblemError(
            f"need T0 <= T_gen,initial <= T_gen,max, got {m.t0_c}, {m.t_gen_initial_c}, "
            f"{m.t_gen_max_c} °C"
        )


class PowertrainStageModel:
    """Stage model backed by a :class:`~exms_gym.powertrain.Powertrain` and a demand.

    Args:
        pt: the powertrain (its objective and cost representation define the problem).
        p_req_w: electrical power request per stage, P_req = 4·P_mot,e + P_aux [W].
        dt_s: stage length [s].
        soc_final_tolerance: |SOC_f − SOC_0| allowed (default: the vehicle config's).
        t_gen_initial_c: initial generator temperature (default: T0).
    """

    def __init__(
        self,
        pt: Any,
        p_req_w: Any,
        dt_s: float = 1.0,
        soc_final_tolerance: float | None = None,
        t_gen_initial_c: float | None = None,
    ) -> None:
        self.pt = pt
        self.dt_s = float(dt_s)
        self.p_req_w = _check_demand(p_req_w, self.dt_s)
        tol = pt.soc_final_tolerance if soc_final_tolerance is None else soc_final_tolerance
        self.soc_min, self.soc_max = float(pt.soc_min), float(pt.soc_max)
        self.soc_initial = float(pt.soc_initial)
        self.soc_final_min = self.soc_initial - tol
        self.soc_final_max = self.soc_initial + tol
        self.t0_c = float(pt.t0_c)
        self.t_gen_initial_c = self.t0_c if t_gen_initial_c is None else float(t_gen_initial_c)
        self.t_gen_max_c = float(pt.t_gen_max_c)
        self.cost_unit = cost_unit(pt.objective)[0]
        self.objective = pt.objective
        _check_window(self)

    @property
    def n_stages(self) -> int:
        return int(self.p_req_w.size)

    def p_batt_range_w(self) -> tuple[float, float]:
        soc = np.linspace(self.soc_min, self.soc_max, 401)
        p_min, p_max = self.pt.battery_power_limits_w(soc)
        return float(np.min(p_min)), float(np.max(p_max))

    def soc_side(self, soc, p_batt_w) -> SocSide:
        b = self.pt.battery_step(soc, p_batt_w, self.dt_s)
        return SocSide(np.asarray(b.soc_next), np.asarray(b.reason, np.int8))

    def temp_side(self, k: int, t_gen_c, p_batt_w) -> TempSide:
        p_gen, _ = self.pt.generator_power_w(self.p_req_w[k], p_batt_w)
        g = self.pt.genset_step(t_gen_c, p_gen, self.dt_s)
        return TempSide(np.asarray(g.t_gen_next_c), np.asarray(g.cost), np.asarray(g.reason))


# --- the exported-problem path ------------------------------------------------------------
PROBLEM_KEYS = (
    "dt_s",
    "p_req_w",
    "soc_grid",
    "temp_grid_c",
    "p_batt_grid_w",
    "soc_initial",
    "soc_final_min",
    "soc_final_max",
    "t_gen_initial_c",
    "t0_c",
    "ocv_soc",
    "ocv_v",
    "r0_soc",
    "r0_ohm",
    "q_batt_c",
    "i_batt_min_a",
    "i_batt_max_a",
    "c_gen_j_per_k",
    "h_gen_w_per_k",
    "t_gen_max_c",
    "p_gen_table_w",
    "node_temp_c",
    "gen_loss_w",
    "running_cost",
    "p_gen_min_w",
    "p_gen_max_w",
    "soc_min",
    "soc_max",
    "optimal_cost",
)
_SCALARS = frozenset(
    {
        "dt_s",
        "soc_initial",
        "soc_final_min",
        "soc_final_max",
        "t_gen_initial_c",
        "t0_c",
        "q_batt_c",
        "i_batt_min_a",
        "i_batt_max_a",
        "c_gen_j_per_k",
        "h_gen_w_per_k",
        "t_gen_max_c",
        "p_gen_min_w",
        "p_gen_max_w",
        "soc_min",
        "soc_max",
        "optimal_cost",
    }
)


def _interp_rows(x: np.ndarray, xp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index and weight of linear interpolation on an increasing axis, clamped at the ends."""
    i = np.clip(np.searchsorted(xp, x, side="right") - 1, 0, xp.size - 2)
    w = np.clip((x - xp[i]) / (xp[i + 1] - xp[i]), 0.0, 1.0)
    return i, w


def bilinear_table(
    t_c: np.ndarray, p_w: np.ndarray, node_t: np.ndarray, p_tab: np.ndarray, table: np.ndarray
) -> np.ndarray:
    """Linear in P_gen, then linear in T_gen between node temperatures (clamped)."""
    it, wt = _interp_rows(t_c, node_t)
    ip, wp = _interp_rows(p_w, p_tab)
    lo = table[it, ip] * (1.0 - wp) + table[it, ip + 1] * wp
    hi = table[it + 1, ip] * (1.0 - wp) + table[it + 1, ip + 1] * wp
    return lo * (1.0 - wt) + hi * wt


class TableStageModel:
    """Stage model backed by the plain arrays of an exported problem (see :data:`PROBLEM_KEYS`).

    The equations are the kernels' (:mod:`exms_gym.kernels`): the zero-order ECM on the
    pack's OCV(SOC) and R0(SOC) tables (linear, clamped), the pack current within
    [i_batt_min_a, i_batt_max_a]; the brake rule and Eq. (17) for T_gen with P_loss,gen
    and the running cost bilinear in the tables over (node temperature, P_gen).
    """

    def __init__(self, arrays: dict[str, Any], cost_unit: str = "objective unit") -> None:
        missing = [k for k in PROBLEM_KEYS if k not in arrays and k != "optimal_cost"]
        if missing:
            raise ProblemError(f"problem arrays miss {missing}")
        a: dict[str, Any] = {}
        for k in PROBLEM_KEYS:
            if k not in arrays:
                continue
            arr = np.asarray(arrays[k], dtype=np.float64)
            if k in _SCALARS:
                if arr.size != 1:
                    raise ProblemError(f"problem array {k} must be a scalar, got shape {arr.shape}")
                v: Any = float(arr.reshape(-1)[0])
                if not np.isfinite(v):
                    raise ProblemError(f"problem scalar {k} is not finite")
            else:
                v = np.squeeze(arr) if k not in ("gen_loss_w", "running_cost") else arr
                if not np.isfinite(v).all():
                    raise ProblemError(f"problem array {k} holds non-finite values")
            a[k] = v
        self.arrays = a
        for k in ("ocv_soc", "r0_soc", "p_gen_table_w", "node_temp_c"):
            x = np.atleast_1d(a[k])
            if x.size < 2 or np.any(np.diff(x) <= 0):
                raise ProblemError(f"problem axis {k} must be strictly increasing (>= 2 points)")
            a[k] = x
        shape = (a["node_temp_c"].size, a["p_gen_table_w"].size)
        for k in ("gen_loss_w", "running_cost"):
            a[k] = np.atleast_2d(a[k])
            if a[k].shape != shape:
                raise ProblemError(f"problem table {k} has shape {a[k].shape}, expected {shape}")
        for k, ax in (("ocv_v", "ocv_soc"), ("r0_ohm", "r0_soc")):
            a[k] = np.atleast_1d(a[k])
            if a[k].shape != a[ax].shape:
                raise ProblemError(f"problem table {k} must match {ax} in length")
        if np.any(a["r0_ohm"] <= 0):
            raise ProblemError("problem table r0_ohm must be positive")
        if a["q_batt_c"] <= 0 or a["c_gen_j_per_k"] <= 0:
            raise ProblemError("q_batt_c and c_gen_j_per_k must be positive")
        if not a["i_batt_min_a"] < 0 < a["i_batt_max_a"]:
            raise ProblemError("need i_batt_min_a < 0 < i_batt_max_a")
        if not a["p_gen_min_w"] < a["p_gen_max_w"]:
            raise ProblemError("need p_gen_min_w < p_gen_max_w")
        self.dt_s = a["dt_s"]
        self.p_req_w = _check_demand(np.atleast_1d(a["p_req_w"]), self.dt_s)
        self.soc_min, self.soc_max = float(a["soc_min"]), float(a["soc_max"])
        self.soc_initial = float(a["soc_initial"])
        self.soc_final_min, self.soc_final_max = (
            float(a["soc_final_min"]),
            float(a["soc_final_max"]),
        )
        self.t0_c, self.t_gen_max_c = float(a["t0_c"]), float(a["t_gen_max_c"])
        self.t_gen_initial_c = float(a["t_gen_initial_c"])
        self.cost_unit = cost_unit
        self.optimal_cost = a.get("optimal_cost")
        _check_window(self)

    @property
    def n_stages(self) -> int:
        return int(self.p_req_w.size)

    def grid_axes_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        a = self.arrays
        return (
            np.atleast_1d(a["soc_grid"]),
            np.atleast_1d(a["temp_grid_c"]),
            np.atleast_1d(a["p_batt_grid_w"]),
        )

    def _ocv_r0(self, soc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        a = self.arrays
        return np.interp(soc, a["ocv_soc"], a["ocv_v"]), np.interp(soc, a["r0_soc"], a["r0_ohm"])

    def p_batt_range_w(self) -> tuple[float, float]:
        soc = np.linspace(self.soc_min, self.soc_max, 401)
        ocv, r0 = self._ocv_r0(soc)
        i_lo, i_hi = self.arrays["i_batt_min_a"], self.arrays["i_batt_max_a"]
        return float(np.min(K.pack_power(ocv, r0, i_lo))), float(
            np.max(K.pack_power(ocv, r0, i_hi))
        )

    def soc_side(self, soc, p_batt_w) -> SocSide:
        soc, p = np.broadcast_arrays(np.asarray(soc, float), np.asarray(p_batt_w, float))
        ocv, r0 = self._ocv_r0(soc)
        a = self.arrays
        out = np.empty((3, soc.size))
        reason = np.empty(soc.size, np.int8)
        K.battery_core_grid(
            _flat(soc), _flat(ocv), _flat(r0), _flat(p), self.dt_s, a["q_batt_c"], 1.0,
            a["i_batt_min_a"], a["i_batt_max_a"], self.soc_min, self.soc_max, out, reason,
        )  # fmt: skip
        return SocSide(out[0].reshape(soc.shape), reason.reshape(soc.shape))

    def generator_power_w(self, k: int, p_batt_w) -> np.ndarray:
        p_batt = np.asarray(p_batt_w, float)
        p_gen = np.empty(p_batt.size)
        brake = np.empty(p_batt.size)
        p_req = np.full(p_batt.size, self.p_req_w[k])
        K.generator_power_grid(p_req, _flat(p_batt), self.arrays["p_gen_min_w"], p_gen, brake)
        return p_gen.reshape(p_batt.shape)

    def temp_side(self, k: int, t_gen_c, p_batt_w) -> TempSide:
        a = self.arrays
        p_gen = self.generator_power_w(k, p_batt_w)
        t, p = np.broadcast_arrays(np.asarray(t_gen_c, float), p_gen)
        pc = np.clip(p, a["p_gen_min_w"], a["p_gen_max_w"])
        loss = bilinear_table(t, pc, a["node_temp_c"], a["p_gen_table_w"], a["gen_loss_w"])
        cost = bilinear_table(t, pc, a["node_temp_c"], a["p_gen_table_w"], a["running_cost"])
        t_next = np.empty(t.size)
        reason = np.empty(t.size, np.int8)
        # the exported problem has one upper limit of P_gen: it binds as P_GEN_HIGH
        K.thermal_core_grid(
            _flat(t), _flat(p), _flat(loss), self.dt_s, a["h_gen_w_per_k"], a["c_gen_j_per_k"],
            self.t0_c, self.t_gen_max_c, a["p_gen_min_w"], a["p_gen_max_w"], a["p_gen_max_w"],
            t_next, reason,
        )  # fmt: skip
        return TempSide(t_next.reshape(t.shape), cost, reason.reshape(t.shape))


def _flat(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).ravel()
