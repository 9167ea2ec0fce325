"""Polynomial-evaluated totals of a DP trajectory: what the DP optimized.

``summary.json`` holds the *model-evaluated* totals: the simulated trajectory on the
model's own tables along the strategy's operating line. The DP itself minimized the §3.5
polynomial approximation of its objective's running cost. :func:`poly_totals` gives each
of the three quantities of a trajectory the polynomial reading: the quantity along the
strategy's line is fitted at every node temperature with that quantity's own degree
(:func:`exms_gym.maps.fit_costs`), then read at the trajectory's (P_gen, T_gen) exactly as
the stage kernel reads a fit — P_gen clamped to the line's range, linear between node
temperatures (clamped at their ends). For the strategy's own objective the fit is the
maps' own, and the total is the DP's forward cost.

A fit of another quantity along the strategy's line need not be positive over the line's
P_gen range (the maps refuse only a non-positive fit of an objective along its own line):
such a polynomial is no reading of a running cost, and that quantity's total is NaN
(:data:`NOT_EVALUABLE` says why): the report shows "—", and a finding that needs it is
not evaluable (:func:`agents.reports.findings.evaluable`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from exms_gym.maps import PolyFit, fit_costs
from exms_gym.objectives import COST_COLUMN, OBJECTIVES, report_unit

__all__ = ["NOT_EVALUABLE", "TOTAL_KEY", "poly_totals"]

#: each quantity's total in a summary (and in :func:`poly_totals`), in its report unit
TOTAL_KEY = {"fuel": "fuel_kg", "exergy_destruction": "exergy_destruction_mj",
             "heat_exergy": "heat_exergy_mj"}  # fmt: skip
#: why a polynomial-evaluated total is NaN
NOT_EVALUABLE = ("its polynomial fit along the strategy's operating line is not positive over "
                 "the P_gen range, so the fit gives no total")  # fmt: skip


def _fit(maps: Any, line: str, quantity: str) -> PolyFit | None:
    """The §3.5 fit of ``quantity`` along the operating line of ``line``; ``None`` where
    that fit is not positive over the line's P_gen range."""
    if line == quantity:
        return maps.fits[quantity]
    own = maps.fits[quantity]
    cost = maps.line(line)[COST_COLUMN[quantity]]
    try:
        return fit_costs(maps.p_gen_w, cost, own.degree, own.paper_rmse_pct)
    except RuntimeError:  # the fit is not positive: no running cost
        return None


def _read(fit: PolyFit, maps: Any, p_gen_w: np.ndarray, t_gen_c: np.ndarray) -> np.ndarray:
    p = np.clip(p_gen_w, maps.p_gen_min_w, maps.p_gen_max_w)
    x = (p - fit.center_w) / fit.half_width_w
    nodes = maps.node_temp_c
    f = np.clip((t_gen_c - nodes[0]) / (nodes[1] - nodes[0]), 0.0, nodes.size - 1)
    it = np.minimum(f.astype(int), nodes.size - 2)
    wt = f - it
    at = np.polynomial.polynomial.polyval(x, fit.coeffs.T)  # [n_T, points]: every node
    k = np.arange(x.size)
    lo, hi = at[it, k], at[it + 1, k]
    return lo * (1.0 - wt) + hi * wt


def poly_totals(
    traj: pd.DataFrame, maps: Any, objective: str, dt_s: float = 1.0
) -> dict[str, float]:
    """Fuel [kg], |X_dest,genset| and |X_heat,genset| [MJ] of the trajectory of the DP of
    ``objective`` (one of the named three), each by its polynomial fit along that
    objective's line (keys :data:`TOTAL_KEY`); NaN for a quantity whose fit along that
    line is not positive (:data:`NOT_EVALUABLE`)."""
    if objective not in OBJECTIVES:
        raise ValueError(f"polynomial totals are defined for {OBJECTIVES}, not {objective!r}")
    p = traj["p_gen_w"].to_numpy(float)
    t = traj["t_gen_c"].to_numpy(float)
    out = {}
    for q in OBJECTIVES:
        fit = _fit(maps, objective, q)
        if fit is None:
            out[TOTAL_KEY[q]] = math.nan
            continue
        rate = _read(fit, maps, p, t)
        out[TOTAL_KEY[q]] = float(np.abs(rate).sum() * dt_s * report_unit(q)[1])
    return out
