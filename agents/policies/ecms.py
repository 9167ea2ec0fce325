"""Equivalent Consumption Minimization Strategy (ECMS) and its adaptive variant (A-ECMS).

At each step, over the candidate genset commands (every ``step_w`` across
[P_gen,min, P_gen,max], evaluated in one compiled pass over the powertrain's element
function at the present state, :func:`~agents.policies.candidates.candidates`), ECMS commands
the feasible one that minimizes the equivalent cost

    J(P_gen) = c(P_gen, T_gen) + s · u · OCV(SOC) · I_batt(P_batt),   P_batt = P_req - P_gen

where c is the objective's running cost (kg/s or W), OCV·I_batt the battery's
electrochemical power (W, positive when discharging, so that the penalty is proportional
to the SOC drop of the step, Eq. 17), ``u`` the genset's least running cost per
electrical joule along the objective's operating line at T0
(the charge-sustaining correction's κ, :mod:`exms_gym.soc_correction`; kg/J for fuel,
J/J for exergy), and
``s`` the dimensionless equivalence factor: s = 1 prices battery energy at the genset's
best rate. This is Pontryagin's minimum principle with a constant co-state
(Paganelli et al. 2002; Serrao, Onori, Rizzoni 2011). Ties go to the lowest P_gen.

:func:`tune_ecms` finds, per mission, the factor that ends the mission charge-sustaining
by bisection: the final SOC is non-decreasing in s (a larger s makes the battery dearer,
so the genset charges more). Each try runs the whole mission, so the factor found knows
the mission's future: on the mission it was tuned on, ECMS is an offline benchmark (its
``describe()`` says ``online: False``), not an online result.

A-ECMS adapts the factor online from the SOC error with a PI law
(Onori, Serrao, Rizzoni 2016, Ch. 6):

    s(t) = s0 + Kp (SOC0 - SOC(t)) + Ki ∫ (SOC0 - SOC) dt

**The heat term.** The generator's temperature follows the Euler step of Eq. (17),
T' = T + Δt (h (T0 − T) + P_loss,gen)/C_gen, and must stay at or below T_gen,max (Eq. 18).
Blind to it, A-ECMS drives the generator to T_gen,max on a hot mission, where only the
commands whose loss the generator sheds within the step remain, P_loss,gen ≤ h (T_max − T0)
(about 40 kW of P_gen on the heat-exergy line); the battery carries the rest until it is
empty or a demand peak asks more than battery and genset can then give together
(munson-slope-aux40 for heat exergy: 391 infeasible steps, SOC down to SOC_min). A-ECMS
therefore prices the one term of Eq. (17) a command sets, the generator's losses, as a
co-state of T_gen would (the minimum principle with T_gen as a second state), once the
generator comes within ``t_margin_k`` = m of its limit:

    J = c + k(T) u P_loss,gen + s [1 + β (ρ(T) − 1)] u OCV I_batt
    k(T) = κ ((T − T_max)/m + 1)²  above T_max − m, 0 below
    ρ(T) = min_P (c + k u P_loss,gen)/P  /  min_P c/P   over the present candidates, P > 0

k is the price of a joule of generator loss in joules of genset electricity: zero below
T_max − m, where J is ECMS's own (the same command, to the bit), and ``kappa_heat`` = κ at
T_max. ρ ≥ 1 is the rise of the genset's best rate that the price brings: battery energy
used now is made up by the genset later, at that dearer rate while the generator stays
hot, and ``heat_carry`` = β ∈ [0, 1] is the share of the rise carried over to the
battery's price. With β = 1 the term only reshapes the genset's choice, towards the
points of least loss per joule (on the heat-exergy line, pulses near 150 kW rather than a
steady 40–80 kW, the losses rising slower than the power there); with β < 1 it also moves
load onto the battery while the generator is hot, so that headroom is left for a demand
peak. It needs no preview: the present T_gen and the present candidates' losses.

Designs measured (the tuned PI gains; quick-grid DP; gap to DP in % / infeasible steps
on munson-slope-aux40; for heat exergy also the infeasible steps on the generated missions
random-1 to random-8, all DP-feasible, as r1, r3, r5–r8 / r2, r4):

Design | fuel | heat exergy | heat, random
--- | --- | --- | ---
none | +0.38 / 0 | +2.49 / 342 | 281 / 779
hard ceiling: only T' ≤ T_max − 5 K where any is feasible | +0.41 / 0 | +3.15 / 370 | 242 / 785
penalty s u · 100 kW · 10 ((T' − T_max)/10 K + 1)² over the last 10 K | +0.36 / 0 | +0.57 / 72 | 0 / 532
loss price, κ = 10, m = 40 K, β = 0 | +0.31 / 0 | +0.57 / 93 | 0 / 529
loss price, κ = 10, m = 40 K, β = 1 | +0.20 / 0 | +0.21 / 0 | 103 / 486
loss price, tuned (fuel κ = 40, m = 10 K; heat κ = 20, m = 30 K; β = 0.5) | +0.53 / 0 | +0.68 / 0 | 0 / 452

The hard ceiling fails by construction: a one-step limit leaves, at the ceiling, only the
commands that hold the temperature there, a steady low power whose loss the generator
just sheds, so the battery drains while the generator stays pinned; the pulses of high
power, the cheapest way to make energy under a heat budget, are excluded when they are
needed. A penalty on the predicted T' is a price on the loss (T' − T is linear in
P_loss,gen over one step) that leaves the battery's price alone, like the loss price with
β = 0: both move load onto the battery, keep headroom for the peaks of the generated
missions and drain the battery on munson-slope-aux40, whose load never lets up. β = 1
ends that mission charge-sustaining but leaves no headroom for a peak. The loss price is
kept, with β between, tuned by :mod:`agents.aecms_tuning`: the one design measured with no
infeasible step on munson-slope-aux40 nor on r1, r3, r5–r8. On r2 and r4 no design
measured avoids them: the DP fills the battery to SOC_max early, knowing the hot end of
the mission, which no present-state term can know.

All parameters per objective from ``configs/agents/aecms.yaml``, written by ``exms
tune-aecms`` (:mod:`agents.aecms_tuning`), tuned once and run unchanged on every mission;
a weighted objective without its own entry averages its terms' (:func:`load_aecms_params`).

Parameter | Unit | Default | Source
--- | --- | --- | ---
``s`` (ECMS) | - | 1.0 | found per mission by :func:`tune_ecms`
``step_w`` | W | 1000 | candidate spacing (the issue: 1 kW steps)
``s0``, ``kp``, ``ki_per_s`` (A-ECMS) | -, -, 1/s | per objective | ``configs/agents/aecms.yaml``
``kappa_heat``, ``t_margin_k``, ``heat_carry`` (A-ECMS) | -, K, - | per objective | ``configs/agents/aecms.yaml``
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from agents.policies.candidates import (
    Candidates,
    candidates,
    command_action,
    fallback_command,
    genset_best_point,
)
from agents.policies.interface import Policy, PolicyError, PolicyInput
from agents.policies.rollout import Trajectory, make_env, simulate
from exms_gym.config import config_path
from exms_gym.powertrain import Powertrain

__all__ = [
    "AECMS_PARAMS",
    "ECMS",
    "AdaptiveECMS",
    "EcmsTuning",
    "ThermalPrice",
    "check_aecms_params",
    "load_aecms_params",
    "tune_ecms",
]

AECMS_CONFIG = config_path("agents", "aecms.yaml")


class ECMS(Policy):
    """ECMS with a constant equivalence factor ``s`` (dimensionless, see the module)."""

    name = "ecms"

    def __init__(self, pt: Powertrain, s: float = 1.0, step_w: float = 1000.0,
                 tuned_on: str | None = None):  # fmt: skip
        if not np.isfinite(s):
            raise PolicyError(f"equivalence factor must be finite; got {s}")
        self.pt, self.objective = pt, pt.objective
        self.s = float(s)
        self.step_w = float(step_w)
        # the mission whose whole run set ``s`` (tune_ecms): then, on that mission, the
        # factor knows the future and the run is no online result
        self.tuned_on = tuned_on
        self.unit = genset_best_point(pt)[1]  # objective unit per electrochemical J

    def factor(self, inp: PolicyInput) -> float:
        return self.s

    def ocv(self, inp: PolicyInput) -> float:
        return float(np.interp(inp.soc, self.pt.soc_table, self.pt.ocv_table_v))

    def equivalent_cost(self, c: Candidates, inp: PolicyInput, s: float) -> np.ndarray:
        """J of every candidate (the module), in the objective's rate unit."""
        return c.cost + s * self.unit * self.ocv(inp) * c.i_batt_a

    def choose(self, inp: PolicyInput, s: float, at_least: float = -np.inf,
               at_most: float = np.inf) -> float:  # fmt: skip
        """The genset command (W) minimizing the equivalent cost with factor ``s``, among
        the feasible ones in [``at_least``, ``at_most``] where there are any (else among
        every feasible one)."""
        c = candidates(self.pt, inp, self.step_w)
        ok = c.feasible
        if not ok.any():
            return fallback_command(self.pt, inp, c)
        within = ok & (c.p_gen_w >= at_least) & (c.p_gen_w <= at_most)
        j = np.where(within if within.any() else ok, self.equivalent_cost(c, inp, s), np.inf)
        return float(c.p_gen_w[int(np.argmin(j))])

    def act(self, inp: PolicyInput) -> np.ndarray:
        return command_action(self.pt, self.choose(inp, self.factor(inp)))

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), "s": self.s, "step_w": self.step_w, "unit": self.unit,
                "tuned_on": self.tuned_on, "online": self.tuned_on is None}  # fmt: skip


class AdaptiveECMS(ECMS):
    """A-ECMS: the factor follows a PI law on the SOC error, the generator's losses are
    priced near T_gen,max (see the module)."""

    name = "aecms"

    def __init__(
        self,
        pt: Powertrain,
        s0: float | None = None,
        kp: float | None = None,
        ki_per_s: float | None = None,
        step_w: float = 1000.0,
        soc_target: float | None = None,
        kappa_heat: float | None = None,
        t_margin_k: float | None = None,
        heat_carry: float | None = None,
    ):
        given = {"s0": s0, "kp": kp, "ki_per_s": ki_per_s, "kappa_heat": kappa_heat,
                 "t_margin_k": t_margin_k, "heat_carry": heat_carry}  # fmt: skip
        if any(v is None for v in given.values()):
            tuned = load_aecms_params(pt.objective)
            given = {k: tuned[k] if v is None else v for k, v in given.items()}
        p = check_aecms_params(given, "A-ECMS")
        super().__init__(pt, s=p["s0"], step_w=step_w)
        self.kp, self.ki = p["kp"], p["ki_per_s"]
        self.thermal = ThermalPrice(p["kappa_heat"], p["t_margin_k"], p["heat_carry"],
                                    pt.t_gen_max_c)  # fmt: skip
        self.soc_target = pt.soc_initial if soc_target is None else float(soc_target)
        self.integral = 0.0

    def reset(self, *, seed: int | None = None) -> None:
        self.integral = 0.0

    def factor(self, inp: PolicyInput) -> float:
        err = self.soc_target - inp.soc
        s = self.s + self.kp * err + self.ki * self.integral
        self.integral += err * inp.dt_s
        return s

    def equivalent_cost(self, c: Candidates, inp: PolicyInput, s: float) -> np.ndarray:
        """ECMS's cost plus the heat term ``k u P_loss``, the battery priced up by the
        share ``heat_carry`` of the rise it brings to the genset's best rate (the module);
        ECMS's own cost where k = 0."""
        th = self.thermal
        k = th.weight(inp.t_gen_c)
        if k == 0.0:
            return super().equivalent_cost(c, inp, s)
        heat = k * self.unit * c.p_loss_gen_w
        on = c.p_gen_w > 0.0
        rise = np.min((c.cost[on] + heat[on]) / c.p_gen_w[on]) / np.min(c.cost[on] / c.p_gen_w[on])
        battery = s * (1.0 + th.carry * (rise - 1.0)) * self.unit * self.ocv(inp)
        return c.cost + heat + battery * c.i_batt_a

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), "s0": self.s, "kp": self.kp, "ki_per_s": self.ki,
                "kappa_heat": self.thermal.kappa, "t_margin_k": self.thermal.margin_k,
                "heat_carry": self.thermal.carry}  # fmt: skip


@dataclass(frozen=True)
class ThermalPrice:
    """The weight ``k(T_gen)`` of the generator's losses (see the module): zero up to
    ``t_max_c - margin_k``, rising with the square of the approach to ``kappa`` at T_max."""

    kappa: float
    margin_k: float
    carry: float
    t_max_c: float

    def weight(self, t_gen_c: float) -> float:
        x = (t_gen_c - self.t_max_c) / self.margin_k + 1.0
        return self.kappa * x * x if x > 0.0 and self.kappa > 0.0 else 0.0


#: the A-ECMS parameters: (least value, whether it is allowed, greatest value allowed)
AECMS_PARAMS: dict[str, tuple[float, bool, float]] = {
    "s0": (0.0, False, np.inf), "kp": (0.0, True, np.inf), "ki_per_s": (0.0, True, np.inf),
    "kappa_heat": (0.0, True, np.inf), "t_margin_k": (0.0, False, np.inf),
    "heat_carry": (0.0, True, 1.0),
}  # fmt: skip


def check_aecms_params(params: dict[str, Any], where: str) -> dict[str, float]:
    """The A-ECMS parameters as floats, each present, finite and within its range.

    Raises:
        PolicyError: naming ``where`` and the parameter that is missing or out of range.
    """
    out = {}
    for key, (least, inclusive, most) in AECMS_PARAMS.items():
        if key not in params:
            raise PolicyError(f"{where}: no A-ECMS parameter {key!r}")
        try:
            v = float(params[key])
        except (TypeError, ValueError):
            raise PolicyError(
                f"{where}: A-ECMS {key} must be a number; got {params[key]!r}"
            ) from None
        if not np.isfinite(v) or v < least or (v == least and not inclusive) or v > most:
            bound = (">=" if inclusive else ">") + f" {least:g}"
            bound += f" and <= {most:g}" if np.isfinite(most) else ""
            raise PolicyError(f"{where}: A-ECMS {key} must be finite and {bound}; got {v}")
        out[key] = v
    return out


def load_aecms_params(objective: str, path: str | Path | None = None) -> dict[str, float]:
    """The tuned A-ECMS parameters (:data:`AECMS_PARAMS`) of one objective.

    A weighted objective without its own entry starts from its terms' parameters averaged
    with its weights (an untuned starting point: the PI term corrects the factor online).

    Raises:
        PolicyError: the file has no entry for the objective, or a value is missing, not
            finite or out of range (naming the file, the objective and the parameter).
    """
    from exms_gym.objectives import check_objective, is_named, objective_weights

    file = Path(path) if path else AECMS_CONFIG
    data = yaml.safe_load(file.read_text())
    name = check_objective(objective)
    entries = data.get("objectives") if isinstance(data, dict) else None
    if not isinstance(entries, dict):
        raise PolicyError(f"{file}: no 'objectives' table of A-ECMS parameters")
    if not is_named(name) and name not in entries:
        w = objective_weights(name)
        parts = {t: load_aecms_params(t, path) for t in w}
        total = sum(w.values())
        return {k: sum(w[t] * parts[t][k] for t in w) / total for k in AECMS_PARAMS}
    entry = entries.get(name)
    if not isinstance(entry, dict):
        raise PolicyError(f"{file}: no A-ECMS parameters for objective {name!r}")
    values = {
        k: v["value"] if isinstance(v, dict) and "value" in v else v for k, v in entry.items()
    }
    return check_aecms_params(values, f"{file}: objective {name!r}")


@dataclass(frozen=True)
class EcmsTuning:
    """The result of :func:`tune_ecms`."""

    s: float
    trajectory: Trajectory
    history: list[tuple[float, float]]  # (s, final SOC) of every run
    within_tolerance: bool


def tune_ecms(
    pt: Powertrain,
    mission: str,
    *,
    s_lo: float = 0.5,
    s_hi: float = 2.0,
    tol: float | None = None,
    max_iter: int = 30,
    step_w: float = 1000.0,
) -> EcmsTuning:
    """The equivalence factor that ends the mission at SOC0 within ``tol``, by bisection.

    The bracket [s_lo, s_hi] is widened (at most 6 times, by a factor of 2) until it
    holds the target; bisection then stops when |SOC_f - SOC0| <= tol/2 (default: half
    the vehicle's charge-sustaining tolerance) or after ``max_iter`` runs, returning the
    run closest to SOC0.

    Raises:
        PolicyError: if no factor within the widened bracket reaches SOC0.
    """
    target = pt.soc_initial
    tol = pt.soc_final_tolerance if tol is None else float(tol)
    history: list[tuple[float, float]] = []
    runs: dict[float, Trajectory] = {}

    env = make_env(pt, mission)

    def run(s: float) -> float:
        tr = simulate(ECMS(pt, s, step_w), env)
        runs[s] = tr
        history.append((s, tr.soc_final))
        return tr.soc_final - target

    f_lo, f_hi = run(s_lo), run(s_hi)
    for _ in range(6):
        if f_lo <= 0.0:
            break
        s_lo /= 2.0
        f_lo = run(s_lo)
    for _ in range(6):
        if f_hi >= 0.0:
            break
        s_hi *= 2.0
        f_hi = run(s_hi)
    if f_lo > 0.0 or f_hi < 0.0:
        raise PolicyError(
            f"ECMS cannot end at SOC0 = {target} on {mission}: final SOC "
            f"{f_lo + target:.4f} at s = {s_lo:g} and {f_hi + target:.4f} at s = {s_hi:g}"
        )
    for _ in range(max_iter):
        best = min(history, key=lambda h: abs(h[1] - target))
        if abs(best[1] - target) <= 0.5 * tol or s_hi - s_lo <= 1e-6 * s_hi:
            break
        mid = 0.5 * (s_lo + s_hi)
        f = run(mid)
        if f < 0.0:
            s_lo = mid
        else:
            s_hi = mid
    s_best, soc_best = min(history, key=lambda h: abs(h[1] - target))
    return EcmsTuning(s_best, runs[s_best], history, abs(soc_best - target) <= tol)
