"""What an ``ExergyHEV-v0`` environment is made of, shared by the single and the vector one.

:class:`EnvCore` validates the environment's arguments (each message names the
argument), builds or takes the powertrain, the SOC correction, the missions' demand and
observation tables (concatenated, with offsets), the spaces, and the parameters of the
step kernel (:mod:`exms_gym.env_kernel`). Its :meth:`EnvCore.step` is the one door into
the kernel: a battery power command per row.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
from gymnasium import spaces

from exms_gym.actions import ActionMap, is_real
from exms_gym.config import VehicleConfig
from exms_gym.env_kernel import S_K, S_OFF, EnvParams, observe_batch, step_batch
from exms_gym.env_missions import as_mission_list, check_bounds, load_demand, mission_observations
from exms_gym.objectives import check_objective
from exms_gym.powertrain import Powertrain
from exms_gym.profiles import Vehicle, config_of
from exms_gym.soc_correction import SocCorrection

__all__ = ["DEFAULT_WEIGHTS", "REWARD_SCALE", "T_GEN_MARGIN_K", "EnvCore", "vehicle_config"]

#: per-objective reward scale: the running cost over one 1 s step is divided by it, so
#: that a step at a few hundred kW of genset output costs about one (a weighted
#: objective's scale is 1 reference second)
REWARD_SCALE: Mapping[str, float] = MappingProxyType(
    {"fuel": 0.01, "exergy_destruction": 1.0e5, "heat_exergy": 5.0e4}  # kg, J, J
)
#: reward weights: the running cost, the quadratic SOC term, the terminal charge term
DEFAULT_WEIGHTS: Mapping[str, float] = MappingProxyType({"cost": 1.0, "soc": 0.0, "terminal": 1.0})
#: the observation's T_gen range reaches this far past T_gen,max
T_GEN_MARGIN_K = 20.0


def vehicle_config(
    vehicle: Vehicle | VehicleConfig | str | Path | None, cfg: Any = None
) -> VehicleConfig | None:
    """The configuration the environment's ``vehicle`` (or its alias ``cfg``) names: a
    profile name, a vehicle file, a :class:`~exms_gym.profiles.Vehicle` or a
    :class:`~exms_gym.config.VehicleConfig`; ``None`` when neither is given.

    Raises:
        ValueError: both given, or a value that names no vehicle (a
            :class:`~exms_gym.config.ConfigError` names the file and the key).
    """
    if vehicle is not None and cfg is not None:
        raise ValueError("give vehicle or its alias cfg, not both")
    name, spec = ("vehicle", vehicle) if vehicle is not None else ("cfg", cfg)
    return config_of(spec, name)


class EnvCore:
    """Everything an environment needs, shared by the single and the vector environment.

    Builds the powertrain (or takes one), the SOC correction, the missions' demand and
    observation tables (concatenated, with offsets), and the parameter arrays of the
    kernel. Validates every argument with a message that names it.
    """

    def __init__(
        self,
        objective: str | Mapping[str, float] = "fuel",
        missions: str | Path | Sequence[str | Path] = "munson-slope",
        aux_power_kw: float | None = None,
        soc_initial: float | tuple[float, float] = 0.6,
        t_gen_initial_c: float | None = None,
        costs: str = "poly",
        preview_horizons_s: Sequence[float] = (10, 30, 60),
        reward_scale: float | None = None,
        reward_weights: dict[str, float] | None = None,
        powertrain: Powertrain | None = None,
        vehicle: Vehicle | VehicleConfig | str | Path | None = None,
        cfg: Vehicle | VehicleConfig | str | Path | None = None,
    ):
        objective = check_objective(objective)
        if costs not in ("poly", "table"):
            raise ValueError(f"unknown costs {costs!r}; expected 'poly' or 'table'")
        cfg = vehicle_config(vehicle, cfg)
        if powertrain is None:
            powertrain = Powertrain(cfg, objective=objective, costs=costs)
        elif powertrain.objective != objective or powertrain.costs != costs:
            raise ValueError(
                f"powertrain is for ({powertrain.objective!r}, {powertrain.costs!r}), "
                f"the environment for ({objective!r}, {costs!r})"
            )
        elif cfg is not None and cfg.digest() != powertrain.cfg.digest():
            raise ValueError("vehicle and powertrain describe different vehicles; give one of them")
        pt = self.pt = powertrain
        self.objective, self.costs = objective, costs

        if is_real(soc_initial):
            lo = hi = float(soc_initial)
        elif (isinstance(soc_initial, Sequence) and not isinstance(soc_initial, str)
              and len(soc_initial) == 2 and all(is_real(x) for x in soc_initial)):  # fmt: skip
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
        if t_gen_initial_c is not None and not is_real(t_gen_initial_c):
            raise ValueError(f"t_gen_initial_c must be a number (C), got {t_gen_initial_c!r}")
        t0 = pt.t0_c if t_gen_initial_c is None else float(t_gen_initial_c)
        if not (math.isfinite(t0) and pt.t0_c <= t0 <= pt.t_gen_max_c):
            raise ValueError(
                f"t_gen_initial_c must lie in [T0, T_gen,max] = "
                f"[{pt.t0_c}, {pt.t_gen_max_c}] C, got {t_gen_initial_c!r}"
            )
        self.t_gen_initial_c = t0

        hz = tuple(preview_horizons_s) if isinstance(preview_horizons_s, Sequence) else ()
        if not hz or any(
            not (is_real(h) and math.isfinite(h) and h >= 1 and h == int(h)) for h in hz
        ):
            raise ValueError(
                f"preview_horizons_s must be a non-empty list of whole seconds >= 1, got "
                f"{preview_horizons_s!r}"
            )
        self.preview_horizons_s = tuple(int(h) for h in hz)

        if reward_scale is not None:
            scale = reward_scale
        else:  # a weighting's running cost is about Σ w per second at the reference point
            scale = REWARD_SCALE.get(objective, 1.0)
        if not (is_real(scale) and math.isfinite(scale) and scale > 0.0):
            raise ValueError(f"reward_scale must be a finite number > 0, got {reward_scale!r}")
        self.reward_scale = float(scale)
        weights = dict(DEFAULT_WEIGHTS)
        if reward_weights is not None and not isinstance(reward_weights, Mapping):
            raise ValueError(f"reward_weights must be a mapping of {tuple(weights)} to numbers, "
                             f"got {reward_weights!r}")  # fmt: skip
        for key, val in (reward_weights or {}).items():
            if key not in DEFAULT_WEIGHTS:
                raise ValueError(f"unknown reward weight {key!r}; expected {tuple(weights)}")
            if not (is_real(val) and math.isfinite(val)):
                raise ValueError(f"reward weight {key!r} must be a finite number, got {val!r}")
            weights[key] = float(val)
        self.reward_weights = weights

        # missions: demand and observation tables, concatenated
        if aux_power_kw is not None and not (
            is_real(aux_power_kw) and math.isfinite(aux_power_kw) and aux_power_kw >= 0
        ):
            raise ValueError(f"aux_power_kw must be a finite number >= 0, got {aux_power_kw!r}")
        aux_kw = None if aux_power_kw is None else float(aux_power_kw)
        names, p_reqs, mobs, offsets, steps = [], [], [], [], []
        off = 0
        for m in as_mission_list(missions):
            name, p_req, speed, grade = load_demand(m, pt.cfg, aux_kw)
            check_bounds(name, p_req, speed, grade)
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
        self.ep = EnvParams(
            dt_s=1.0, reward_scale=self.reward_scale, w_cost=weights["cost"],
            w_soc=weights["soc"], w_terminal=weights["terminal"],
            soc_span=pt.soc_max - pt.soc_min, t_obs_lo_c=t_lo,
            t_obs_span_k=pt.t_gen_max_c + T_GEN_MARGIN_K - t_lo,
        )  # fmt: skip
        self._packed = (*pt.kernel_params.packed(), tuple(self.ep))
        self.action_map: ActionMap = pt.action_map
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

    def p_req_w(self, st: np.ndarray) -> np.ndarray:
        """The demand of the coming step of every row of the state array ``st`` [W]."""
        return self.p_req_all[(st[:, S_OFF] + st[:, S_K]).astype(np.int64)]

    def step(self, st, p_batt_cmd, skip, out, obs) -> None:
        """Advance the rows of ``st`` not in ``skip`` with the battery power commands [W]."""
        bp_t, gp_t, ep_t = self._packed
        step_batch(st, p_batt_cmd, skip, self.p_req_all, self.mobs_all, bp_t, gp_t, ep_t,
                   self.cs, self.cum_tab, out, obs)  # fmt: skip

    def observe(self, st, obs) -> None:
        observe_batch(st, self.mobs_all, self._packed[2], obs)
