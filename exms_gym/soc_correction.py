"""Charge-sustaining equivalence: the price of a final SOC deviation in an objective's unit.

A run that ends with less charge than it started with has borrowed energy from the
battery; a fair comparison between strategies (and the environment's terminal reward)
charges it back at the cheapest rate at which the genset could have produced it:

    ΔE = Q_batt · ∫_{SOC_f}^{SOC_0} OCV(SOC) dSOC                       (J)
    ΔJ = κ · ΔE,   κ = min over P_gen > 0 of  c(P_gen, T0) / P_gen      (objective unit / J)

where OCV is the pack's open-circuit voltage, Q_batt the pack capacity in coulombs, and
c(P_gen, T0) the objective's running cost (kg/s for ``fuel``, W for the two exergy
objectives, magnitudes) along that objective's own optimal operating line at the first
node temperature T0, in the cost representation of the powertrain (``poly`` or
``table``). ΔE is the electrochemical energy between the two states of charge: the
stored energy that the ohmic losses do not reach. ΔJ is exactly zero when SOC_f = SOC_0
(the same arithmetic on both sides), positive when SOC_f < SOC_0 (a penalty) and
negative when SOC_f > SOC_0 (a credit).

The integral is exact for the powertrain's own OCV table (piecewise linear on a uniform
SOC grid): a cumulative trapezoid on the nodes plus the partial segment. The scalar
element :func:`ocv_integral_elem` is compiled with numba and is what the environment's
step kernel calls, so that the return and :meth:`SocCorrection.cost` agree to round-off.

Parameter | Unit | Default | Source
--- | --- | --- | ---
``capacity_c`` | C | ``cfg.battery.capacity_c`` (pack) | configs/vehicle/m_atv.yaml
``soc_table``, ``ocv_table_v`` | -, V | ``Powertrain.soc_table``, ``.ocv_table_v`` | pack OCV
``cost_per_joule`` | kg/J or J/J | best ratio along the line at T0 | the genset maps
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

__all__ = ["SocCorrection", "ocv_integral_elem", "cumulative_ocv_integral"]


def cumulative_ocv_integral(soc_table: np.ndarray, ocv_table_v: np.ndarray) -> np.ndarray:
    """∫_{soc_table[0]}^{soc_table[i]} OCV dSOC at every node (V), trapezoidal (exact)."""
    soc = np.asarray(soc_table, float)
    ocv = np.asarray(ocv_table_v, float)
    if soc.ndim != 1 or soc.shape != ocv.shape or soc.size < 2:
        raise ValueError("soc_table and ocv_table_v must be 1-D arrays of the same length >= 2")
    step = np.diff(soc)
    if not np.all(step > 0.0) or not np.allclose(step, step[0], rtol=1e-9, atol=0.0):
        raise ValueError("soc_table must be uniform and strictly increasing")
    return np.concatenate([[0.0], np.cumsum(0.5 * (ocv[1:] + ocv[:-1]) * step)])


@nb.njit(cache=True, inline="always")
def ocv_integral_elem(soc, soc0, dsoc, ocv_tab, cum_tab):
    """∫_{soc0}^{soc} OCV dSOC (V) of the piecewise-linear table; clamped at its ends."""
    n = ocv_tab.size
    f = (soc - soc0) / dsoc
    if f <= 0.0:
        return 0.0
    if f >= n - 1:
        return cum_tab[n - 1]
    i = int(f)
    w = f - i
    ocv_s = ocv_tab[i] * (1.0 - w) + ocv_tab[i + 1] * w
    return cum_tab[i] + 0.5 * (ocv_tab[i] + ocv_s) * w * dsoc


@nb.njit(cache=True)
def _energy_between(soc_from, soc_to, soc0, dsoc, ocv_tab, cum_tab, q_c, out):
    for n in range(soc_from.size):
        a = ocv_integral_elem(soc_from[n], soc0, dsoc, ocv_tab, cum_tab)
        b = ocv_integral_elem(soc_to[n], soc0, dsoc, ocv_tab, cum_tab)
        out[n] = q_c * (a - b)


@dataclass(frozen=True)
class SocCorrection:
    """The charge-sustaining equivalence of one objective on one powertrain.

    Build it with :meth:`from_powertrain`; then ``corr.cost(soc_final, soc_initial)`` is
    the cost (kg or J) to add to a run's objective. Arrays broadcast.
    """

    objective: str
    capacity_c: float
    soc_table: np.ndarray
    ocv_table_v: np.ndarray
    cum_ocv_v: np.ndarray
    cost_per_joule: float
    p_gen_best_w: float

    def __post_init__(self) -> None:
        if not (np.isfinite(self.capacity_c) and self.capacity_c > 0.0):
            raise ValueError(f"capacity_c must be finite and > 0, got {self.capacity_c}")
        if not (np.isfinite(self.cost_per_joule) and self.cost_per_joule > 0.0):
            raise ValueError(f"cost_per_joule must be finite and > 0, got {self.cost_per_joule}")

    @classmethod
    def from_tables(
        cls,
        objective: str,
        capacity_c: float,
        soc_table: np.ndarray,
        ocv_table_v: np.ndarray,
        p_gen_w: np.ndarray,
        running_cost_t0: np.ndarray,
    ) -> SocCorrection:
        """From an OCV table and the running cost along the line at T0 (per second, SI)."""
        p = np.asarray(p_gen_w, float)
        c = np.asarray(running_cost_t0, float)
        if p.shape != c.shape or p.ndim != 1:
            raise ValueError("p_gen_w and running_cost_t0 must be 1-D arrays of the same length")
        if not (np.isfinite(p).all() and np.isfinite(c).all()):
            raise ValueError("p_gen_w and running_cost_t0 must be finite")
        ok = p > 1.0  # the ratio is meaningless at zero output
        if not ok.any():
            raise ValueError("the operating line has no point with P_gen > 0")
        ratio = np.where(ok, c / np.where(ok, p, 1.0), np.inf)
        k = int(np.argmin(ratio))
        cum = cumulative_ocv_integral(soc_table, ocv_table_v)
        return cls(
            objective=objective,
            capacity_c=float(capacity_c),
            soc_table=np.asarray(soc_table, float),
            ocv_table_v=np.asarray(ocv_table_v, float),
            cum_ocv_v=cum,
            cost_per_joule=float(ratio[k]),
            p_gen_best_w=float(p[k]),
        )

    @classmethod
    def from_powertrain(cls, pt) -> SocCorrection:
        """For ``pt.objective`` in ``pt.costs`` representation (a :class:`Powertrain`)."""
        tables = pt.cost_tables()
        return cls.from_tables(
            pt.objective,
            pt.cfg.battery.capacity_c,
            pt.soc_table,
            pt.ocv_table_v,
            tables["p_gen_table_w"],
            tables["running_cost"][0],
        )

    # -- the equivalence ---------------------------------------------------------------
    @property
    def params(self) -> np.ndarray:
        """[soc_table0, dsoc, capacity_c, cost_per_joule] for compiled callers."""
        dsoc = self.soc_table[1] - self.soc_table[0]
        return np.array([self.soc_table[0], dsoc, self.capacity_c, self.cost_per_joule])

    def energy_j(self, soc_final, soc_initial) -> np.ndarray:
        """Q_batt ∫_{SOC_f}^{SOC_0} OCV dSOC (J): positive when charge was drawn."""
        sf = np.asarray(soc_final, float)
        s0 = np.asarray(soc_initial, float)
        for name, v in (("soc_final", sf), ("soc_initial", s0)):
            if not np.isfinite(v).all():
                raise ValueError(f"{name} must be finite; got NaN or infinite values")
            if np.any((v < self.soc_table[0]) | (v > self.soc_table[-1])):
                raise ValueError(
                    f"{name} must lie in [{self.soc_table[0]}, {self.soc_table[-1]}], got {v}"
                )
        a, b = np.broadcast_arrays(s0, sf)
        out = np.empty(a.size)
        p = self.params
        _energy_between(
            np.array(a, float).ravel(), np.array(b, float).ravel(),
            p[0], p[1], self.ocv_table_v, self.cum_ocv_v, p[2], out,
        )  # fmt: skip
        return out.reshape(a.shape)

    def cost(self, soc_final, soc_initial) -> np.ndarray:
        """ΔJ = κ·ΔE in the objective's unit (kg for fuel, J for exergy)."""
        return self.cost_per_joule * self.energy_j(soc_final, soc_initial)

    def corrected(self, cost, soc_final, soc_initial) -> np.ndarray:
        """A run's objective plus the price of its final SOC deviation."""
        return np.asarray(cost, float) + self.cost(soc_final, soc_initial)
