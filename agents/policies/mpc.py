"""Model-predictive control (MPC): a DP over the next ``horizon_s`` seconds at every step.

At step k the controller takes the demand of the present step and a preview of the next
H − 1 (H = horizon_s/dt), solves the DP over them from the present state
(:class:`~agents.policies.horizon.HorizonDP`: the offline DP's grid, tables and kernels on
a window around the state; 1 s stages over the first ``fine_s`` seconds, then stages of
``block_s`` seconds at the previewed demand's mean over them), applies the first control
and solves again at the next step.
It is the one policy of the bench that looks ahead, by design: the preview is read from
the mission it is built for. Every constraint of Eq. (18), T_gen ≤ T_gen,max included, is
met within the horizon on the grid, and the applied control is checked at the true state.

Terminal cost J_H(SOC, T_gen), in the objective's SI unit:

- ``mpc``: the price of a deficit, κ·Q_batt·∫_{SOC_H}^{SOC_0} OCV dSOC at the genset's
  best rate (the charge-sustaining equivalence of :mod:`exms_gym.soc_correction`), zero
  for a surplus, plus the offline DP's terminal penalty (the same slope rule) outside a
  band: the charge that the rest of the mission, t_rest after the horizon's end, can bring
  back to the window SOC_0 ± tolerance at ``recovery_w`` (|E| ≤ E_tol + recovery_w·t_rest).
  At the mission's end the band is the window, the offline problem's own terminal
  condition; before it, the band narrows as the end nears. No offline result enters it:
  an online controller, and a charge-sustaining one (docs/modelling.md §10.8). A
  surplus credited at the best rate, as the SOC correction credits it, is worth more than
  its marginal cost while the genset runs anyway: it made the controller end with a full
  pack (SOC 0.80 on munson-slope for exergy destruction) and a negative "gap".
- ``mpc_dp``: the offline DP's cost-to-go J_{k+H}(SOC, T_gen) of the same mission on the
  same grid (:attr:`dp_benchmark.solver.DPSolution.cost_to_go`, solved once). It knows
  the whole mission, so it is not an online result: an upper bound of what the preview
  buys, reported beside ``mpc`` under the name ``mpc_dp (offline DP terminal)``.

Preview: perfect by default (the mission's own demand). With ``noise`` > 0 the demand
previewed at step k for step k + j (j ≥ 1; the present one is exact) is

    P̂ = P_req[k + j] · (1 + σ(j·dt)·z_j),   σ(t) = noise · t / noise_at_s,
    z_j = (η_1 + ... + η_j) / √j,   η_i ~ N(0, 1) independent

so that its relative error at look-ahead t has standard deviation σ(t), growing linearly
with how far ahead the forecast looks, and errors at two look-aheads are correlated as a
random walk's (corr(z_i, z_j) = √(i/j)): a forecast that drifts off, which the coarse
stages' mean does not average away as it would white noise. The η are drawn anew at every
step (a new forecast, independent of the last) from a generator seeded at ``reset``
(``seed``); a previewed demand is capped at the most the powertrain can deliver (P_gen,max
plus the pack's largest discharge power).

Parameter | Unit | Default | Source
--- | --- | --- | ---
``horizon_s`` | s | 240 | ``configs/agents/mpc.yaml`` (chosen by measurement)
``fine_s`` | s | 10 | ``configs/agents/mpc.yaml``: 1 s stages first
``block_s`` | s | 20 | ``configs/agents/mpc.yaml``: then stages of 20 s
``block_d_p_batt_w`` | W | 4000 | ``configs/agents/mpc.yaml``: their battery-power step
``recovery_w`` | W | 2000 | ``configs/agents/mpc.yaml``: the charge band's width (by measurement)
``grid`` | - | 0.1 %, 2 °C, 1 kW | ``configs/agents/mpc.yaml``: the quick DP grid
``noise`` | - | 0 (perfect) | ``configs/agents/mpc.yaml``
``noise_at_s`` | s | 60 | ``configs/agents/mpc.yaml``
``seed`` | - | 0 | ``configs/agents/mpc.yaml``
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from agents.policies.candidates import candidates, command_action, fallback_command
from agents.policies.horizon import HorizonDP, Plan
from agents.policies.interface import Policy, PolicyError, PolicyInput
from dp_benchmark.backward import terminal_slope
from dp_benchmark.grid import DPGrid
from dp_benchmark.kernels import BIG
from exms_gym.actions import is_real
from exms_gym.config import config_path, read_yaml
from exms_gym.powertrain import Powertrain

__all__ = [
    "MPC",
    "MPC_CONFIG",
    "MPC_POLICIES",
    "MPC_SETTINGS",
    "DPTerminalMPC",
    "load_mpc_settings",
    "make_mpc",
    "parse_mpc_name",
]

MPC_CONFIG = config_path("agents", "mpc.yaml")
#: the policy names of the evaluation, and what each is called in its results
MPC_POLICIES = {"mpc": "mpc", "mpc_dp": "mpc_dp (offline DP terminal)"}
_GRID_KEYS = ("d_soc", "d_temp_c", "d_p_batt_w")
#: the settings a policy name may carry (``mpc:noise=0.2:horizon_s=60``)
MPC_SETTINGS = ("horizon_s", "fine_s", "block_s", "block_d_p_batt_w", "recovery_w", "noise",
                "noise_at_s", "seed")  # fmt: skip


def parse_mpc_name(name: str) -> tuple[str, dict[str, float]]:
    """``mpc`` or ``mpc_dp``, and the settings a name carries after it, ``:key=value``
    each (:data:`MPC_SETTINGS`), e.g. ``mpc:noise=0.2:horizon_s=60``.

    Raises:
        ValueError: another name, an unknown key, a value that is not a number or that the
            controller refuses.
    """
    base, *parts = name.split(":")
    if base not in MPC_POLICIES:
        raise ValueError(f"{name!r} is not an MPC policy; expected one of {tuple(MPC_POLICIES)}")
    out: dict[str, float] = {}
    for part in parts:
        key, eq, text = part.partition("=")
        if key not in MPC_SETTINGS or not eq:
            raise ValueError(f"{name!r}: {part!r} is not key=value with a key among "
                             f"{', '.join(MPC_SETTINGS)}")  # fmt: skip
        try:
            out[key] = float(text)
        except ValueError:
            raise ValueError(f"{name!r}: {key} = {text!r} is not a number") from None
    try:
        _checked_settings(out)
    except PolicyError as err:
        raise ValueError(f"{name!r}: {err}") from None
    return base, out


def _checked_settings(s: dict[str, float], dt_s: float = 1.0) -> None:
    """Refuse (PolicyError) a setting of :data:`MPC_SETTINGS` that the controller refuses."""
    for key in ("horizon_s", "fine_s", "block_s"):
        if key in s:
            _steps(s[key], dt_s, key)
    for key, low in (("noise", "a finite number >= 0"),
                     ("noise_at_s", "a positive number of seconds"),
                     ("block_d_p_batt_w", "a positive power (W)"),
                     ("recovery_w", "a finite power >= 0 (W)")):  # fmt: skip
        v = s.get(key)
        bad = v is not None and (not is_real(v) or not math.isfinite(v) or v < 0
                                 or (v == 0 and key not in ("noise", "recovery_w")))  # fmt: skip
        if bad:
            raise PolicyError(f"{key} must be {low}, got {v!r}")
    if "seed" in s and (not is_real(s["seed"]) or s["seed"] != int(s["seed"])):
        raise PolicyError(f"seed must be a whole number, got {s['seed']!r}")


def load_mpc_settings(path: str | Path | None = None) -> dict[str, Any]:
    """The MPC defaults: :data:`MPC_SETTINGS` and ``grid`` (a :class:`DPGrid`).

    Raises:
        PolicyError: naming the file and the key, for a missing or malformed entry.
    """
    file = Path(path) if path else MPC_CONFIG
    try:
        data = read_yaml(file.read_bytes(), file, ValueError) or {}
    except (OSError, ValueError) as err:
        raise PolicyError(f"{file}: {err}" if isinstance(err, OSError) else str(err)) from None
    if not isinstance(data, dict):
        raise PolicyError(f"{file}: the MPC settings must be a mapping")
    out: dict[str, Any] = {}

    def value(entry: Any, key: str) -> float:
        if not isinstance(entry, dict) or "value" not in entry or not entry.get("source"):
            raise PolicyError(f"{file}: {key} must be a mapping with a value and a source")
        v = entry["value"]
        if not is_real(v) or not math.isfinite(v):
            raise PolicyError(f"{file}: {key} must be a finite number, got {v!r}")
        return float(v)

    for key in MPC_SETTINGS:
        out[key] = value(data.get(key), key)
    grid = data.get("grid")
    if not isinstance(grid, dict):
        raise PolicyError(f"{file}: grid must be a mapping of {_GRID_KEYS}")
    steps = [value(grid.get(k), f"grid.{k}") for k in _GRID_KEYS]
    try:
        out["grid"] = DPGrid(steps[0], steps[1], steps[2], name="mpc")
    except ValueError as err:
        raise PolicyError(f"{file}: {err}") from None
    out["seed"] = int(out["seed"])
    return out


def _steps(value: Any, dt_s: float, name: str) -> int:
    """``value`` seconds as a whole number of steps >= 1, else a PolicyError naming it."""
    if not is_real(value) or not math.isfinite(value) or value <= 0:
        raise PolicyError(f"{name} must be a positive number of seconds, got {value!r}")
    steps = float(value) / dt_s
    if abs(steps - round(steps)) > 1e-9 * max(steps, 1.0) or round(steps) < 1:
        raise PolicyError(f"{name} = {value} s is not a whole number of {dt_s} s steps")
    return int(round(steps))


class MPC(Policy):
    """Receding-horizon DP with the SOC correction's equivalence as terminal cost.

    Args:
        pt: the powertrain (its objective is the MPC's).
        p_req_w: the mission's demand per step (what the preview reads).
        horizon_s: the horizon, a whole number of steps (default: the config's).
        fine_s: the first stages of the horizon, one step each; past them, stages of
            ``block_s`` (the demand averaged over them) on fixed steps of the mission, the
            last ending with it (:meth:`~agents.policies.horizon.HorizonDP.schedule`).
        block_s: the length of the coarse stages (one step: every stage one step).
        block_d_p_batt_w: the battery-power step of the coarse stages' controls.
        recovery_w: the power at which the rest of the mission is taken to bring the
            charge back to the window: the band of :meth:`terminal` (0: the window at
            every horizon's end).
        grid: the DP grid of the solves (default: the config's).
        noise: relative standard deviation of the preview at ``noise_at_s`` ahead (0: a
            perfect preview); see the module docstring.
        noise_at_s: the look-ahead at which the preview's error is ``noise``.
        seed: of the preview's noise (``reset(seed=...)`` replaces it).
        dt_s: the step length.
    """

    name = "mpc"

    def __init__(self, pt: Powertrain, p_req_w, *, horizon_s=None, fine_s=None, block_s=None,
                 block_d_p_batt_w=None, recovery_w=None, grid: DPGrid | None = None, noise=None,
                 noise_at_s=None,
                 seed: int | None = None, dt_s: float = 1.0,
                 config: str | Path | None = None):  # fmt: skip
        cfg = load_mpc_settings(config)
        given = {"horizon_s": horizon_s, "fine_s": fine_s, "block_s": block_s,
                 "block_d_p_batt_w": block_d_p_batt_w, "recovery_w": recovery_w, "noise": noise,
                 "noise_at_s": noise_at_s, "seed": seed}  # fmt: skip
        s = {k: cfg[k] if v is None else v for k, v in given.items()}
        self.pt, self.objective, self.dt_s = pt, pt.objective, float(dt_s)
        _checked_settings(s, self.dt_s)
        self.horizon = _steps(s["horizon_s"], self.dt_s, "horizon_s")
        self.horizon_s = self.horizon * self.dt_s
        self.fine = min(_steps(s["fine_s"], self.dt_s, "fine_s"), self.horizon)
        self.block = _steps(s["block_s"], self.dt_s, "block_s")
        self.block_d_p_batt_w = float(s["block_d_p_batt_w"])
        self.recovery_w = float(s["recovery_w"])
        self.noise, self.noise_at_s = float(s["noise"]), float(s["noise_at_s"])
        self.seed = int(s["seed"])
        self.grid = cfg["grid"] if grid is None else grid
        p = np.asarray(p_req_w, float)
        if p.ndim != 1 or p.size < 1 or not np.isfinite(p).all():
            raise PolicyError("p_req_w must be a non-empty 1-D array of finite demands (W)")
        self.p_req_w = p
        self.dp = HorizonDP(pt, self.grid, p, self.dt_s, self.block, self.block_d_p_batt_w)
        soc = self.dp.axes.soc
        from exms_gym.soc_correction import SocCorrection

        corr = SocCorrection.from_powertrain(pt)
        j = np.full(soc.size + 2, BIG, np.float32)
        # a deficit priced at the genset's best rate; a surplus worth nothing (see terminal)
        j[: soc.size] = np.maximum(corr.cost(soc, pt.soc_initial), 0.0)
        self._equivalence = j
        self._band(corr, soc)
        self.p_serve_max_w = float(pt.p_gen_max_w + np.max(pt.battery_power_limits_w(soc)[1]))
        self.reset()

    def reset(self, *, seed: int | None = None) -> None:
        if seed is not None:
            self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)
        self.diagnostics = {"steps": 0, "solve_s": 0.0, "short_plans": 0, "not_viable": 0,
                            "fallbacks": 0, "evaluations": 0}  # fmt: skip

    # -- the terminal cost and the preview ------------------------------------------------
    def _band(self, corr, soc: np.ndarray) -> None:
        """The band the horizon's end must keep to (see :meth:`terminal`): the energy
        E(SOC) = Q_batt ∫_SOC^{SOC_0} OCV dSOC on the grid, the window's own energy and the
        slope of the offline DP's terminal penalty (the same rule), per joule."""
        from dp_benchmark.solver import TERMINAL_STAGES

        pt = self.pt
        tol = max(float(pt.soc_final_tolerance), float(soc[1] - soc[0]))
        slope = terminal_slope(self.dp.cost_rate_bound * self.dt_s, tol, TERMINAL_STAGES)
        s0 = pt.soc_initial
        self._energy = np.abs(corr.energy_j(soc, s0))
        e_tol = corr.energy_j(
            np.array([s0 - pt.soc_final_tolerance, s0 + pt.soc_final_tolerance]), s0
        )
        self._e_tol = float(np.max(np.abs(e_tol)))
        self._slope_e = slope * tol / max(self._e_tol, float(np.abs(corr.energy_j(s0 + tol, s0))))

    def terminal(self, k: int, n: int, c: int, d: int) -> np.ndarray:
        """J at the horizon's end (stage k + n) over the T columns [c, d): the equivalence,
        plus the offline DP's terminal penalty outside the band of charge the rest of the
        mission can still bring back to the window at ``recovery_w`` (at the mission's
        end, the window SOC_0 ± tolerance itself)."""
        t_rest = (self.p_req_w.size - k - n) * self.dt_s
        allow = self._e_tol + self.recovery_w * t_rest
        j = self._equivalence.copy()
        j[: self._energy.size] += self._slope_e * np.maximum(self._energy - allow, 0.0)
        return np.repeat(j[:, None], d - c, axis=1)

    def preview(self, k: int, n: int) -> np.ndarray:
        """The demand of steps k..k+n−1 as seen at step k (the present one exact)."""
        p = self.p_req_w[k : k + n].copy()
        if self.noise > 0.0:
            j = np.arange(1, self.horizon)
            # a random walk along the look-ahead, scaled to unit variance at every j
            z = (np.cumsum(self.rng.standard_normal(self.horizon - 1)) / np.sqrt(j))[: n - 1]
            sigma = self.noise * self.dt_s * j[: n - 1] / self.noise_at_s
            p[1:] = np.minimum(p[1:] * (1.0 + sigma * z), self.p_serve_max_w)
        return p

    # -- acting ---------------------------------------------------------------------------
    def plan(self, inp: PolicyInput) -> Plan:
        """The horizon's plan at this step (its first control is what :meth:`act` applies)."""
        k = inp.k
        n_all = self.p_req_w.size
        if not 0 <= k < n_all:
            raise PolicyError(f"{self.name}: step {k} lies outside the mission's {n_all} steps")
        if abs(inp.p_req_w - self.p_req_w[k]) > 1e-6 * max(1.0, abs(self.p_req_w[k])):
            raise PolicyError(f"{self.name}: the demand at step {k} is {inp.p_req_w:.1f} W, the "
                              f"preview's {self.p_req_w[k]:.1f} W: not the mission it was built "
                              "for")  # fmt: skip
        if abs(inp.dt_s - self.dt_s) > 1e-12:
            raise PolicyError(f"{self.name}: steps of {inp.dt_s} s, built for {self.dt_s} s")
        n = min(self.horizon, n_all - k)

        def terminal(m: int, c: int, d: int) -> np.ndarray:
            return self.terminal(k, m, c, d)

        preview = self.preview(k, n) if self.noise > 0.0 else None
        return self.dp.solve(inp.soc, inp.t_gen_c, n, terminal, k=k, p_req_w=preview,
                             fine=self.fine)  # fmt: skip

    def act(self, inp: PolicyInput) -> np.ndarray:
        t0 = time.perf_counter()
        plan = self.plan(inp)
        d = self.diagnostics
        d["steps"] += 1
        d["evaluations"] += plan.evaluations
        d["short_plans"] += int(plan.halved)
        d["not_viable"] += int(not plan.viable)
        if np.isfinite(plan.p_gen_w):
            p_gen = plan.p_gen_w
        else:  # no grid control is feasible here: the bench's common fallback
            d["fallbacks"] += 1
            c = candidates(self.pt, inp)
            ok = c.feasible
            p_gen = float(c.p_gen_w[ok][np.argmin(c.cost[ok])]) if ok.any() else (
                fallback_command(self.pt, inp, c))  # fmt: skip
        d["solve_s"] += time.perf_counter() - t0
        return command_action(self.pt, p_gen)

    def describe(self) -> dict[str, Any]:
        g = self.grid
        return {**super().describe(), "horizon_s": self.horizon_s,
                "fine_s": self.fine * self.dt_s, "block_s": self.block * self.dt_s,
                "block_d_p_batt_w": self.block_d_p_batt_w, "recovery_w": self.recovery_w,
                "noise": self.noise,
                "noise_at_s": self.noise_at_s, "seed": self.seed, "terminal": "deficit price and charge band",
                "online": True, "grid": {k: getattr(g, k) for k in _GRID_KEYS}}  # fmt: skip


class DPTerminalMPC(MPC):
    """MPC whose terminal cost is the offline DP's cost-to-go: not an online result.

    Args:
        solution: the offline DP of the same mission and objective on the MPC's grid
            (:func:`dp_benchmark.solver.solve`), whose ``cost_to_go`` it reads.
        (the rest as :class:`MPC`)
    """

    name = MPC_POLICIES["mpc_dp"]

    def __init__(self, pt: Powertrain, p_req_w, solution, **kwargs):
        super().__init__(pt, p_req_w, **kwargs)
        ax = solution.axes
        same = all(np.array_equal(getattr(ax, a), getattr(self.dp.axes, a))
                   for a in ("soc", "temp_c", "p_batt_w"))  # fmt: skip
        if not same or solution.cost_to_go.shape[0] != self.p_req_w.size + 1:
            raise PolicyError(
                f"{self.name}: the DP solution is not of this mission on the MPC's grid"
            )
        self.cost_to_go = solution.cost_to_go

    def terminal(self, k: int, n: int, c: int, d: int) -> np.ndarray:
        return np.ascontiguousarray(self.cost_to_go[k + n][:, c:d], dtype=np.float32)

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), "terminal": "offline DP cost-to-go", "online": False,
                "note": "knows the whole mission through the DP's cost-to-go: an upper bound "
                "of what the preview buys, not an online result"}  # fmt: skip


def make_mpc(name: str, mission, objective: Any = "fuel", *, pt: Powertrain | None = None,
             **settings: Any) -> MPC:  # fmt: skip
    """``mpc`` or ``mpc_dp`` for a mission (a name or a file) and an objective.

    ``mpc_dp`` solves the offline DP of the mission on the MPC's grid first (seconds on
    the quick grid). ``settings`` go to :class:`MPC` (``horizon_s``, ``noise``, ...).

    Raises:
        PolicyError: an unknown name or objective, an objective other than ``pt``'s, a
            bad setting, or (``mpc_dp``) a mission the offline DP finds infeasible.
    """
    from exms_gym.env_missions import load_demand
    from exms_gym.objectives import check_objective

    try:
        base, named = parse_mpc_name(name)
    except ValueError as err:
        raise PolicyError(str(err)) from None
    settings = {**named, **settings}
    if "seed" in settings:
        settings["seed"] = int(settings["seed"])
    try:
        objective = check_objective(objective)
    except ValueError as err:
        raise PolicyError(f"objective: {err}") from None
    if pt is None:
        pt = Powertrain(objective=objective)
    elif pt.objective != objective:
        raise PolicyError(f"objective {objective!r} is not the powertrain's {pt.objective!r}")
    p_req = load_demand(mission, pt.cfg, None)[1]
    pol: MPC
    if base == "mpc":
        pol = MPC(pt, p_req, **settings)
    else:
        from dp_benchmark.problem import PowertrainStageModel
        from dp_benchmark.solver import solve

        grid = settings.get("grid") or load_mpc_settings(settings.get("config"))["grid"]
        try:
            sol = solve(PowertrainStageModel(pt, p_req, settings.get("dt_s", 1.0)), grid,
                        store_policy=False)  # fmt: skip
        except ValueError as err:  # the DP's InfeasibleProblemError among them
            raise PolicyError(
                f"{base}: no offline DP to take the terminal cost from: {err}"
            ) from None
        pol = DPTerminalMPC(pt, p_req, sol, **settings)
    if named:  # the settings in the name name its results
        what = ", ".join(f"{k}={v:g}" for k, v in named.items())
        pol.name = f"{pol.name[:-1]}; {what})" if pol.name.endswith(")") else f"{pol.name} ({what})"
    return pol
