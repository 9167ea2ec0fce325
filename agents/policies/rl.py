"""Learned policies: stable-baselines3 models (PPO, SAC) behind the policy interface.

A trained policy is a folder (or the ``model.zip`` inside it) holding:

File | What
--- | ---
``model.zip`` | the stable-baselines3 model (``PPO`` or ``SAC``)
``vecnormalize.pkl`` | the observation normalization (``VecNormalize`` statistics), if used
``meta.json`` | algorithm, objective, missions, seed, hyperparameters, command, measured gap

Shipped policies live in ``agents/data/policies/<algo>-<objective>/``.
"""

from __future__ import annotations

import json
import pickle
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from agents.policies.interface import Policy, PolicyError, PolicyInput
from exms_gym.config import shipped_path

__all__ = [
    "ALGOS",
    "SHIPPED_DIR",
    "RLPolicy",
    "ResidualAction",
    "load_algo",
    "residual_to_action",
    "soc_feedback",
    "shipped_policy_dir",
]

SHIPPED_DIR = shipped_path("agents", "data", "policies")
ALGOS = ("ppo", "sac")


def load_algo(name: str):
    """The stable-baselines3 class of an algorithm name (``ppo`` or ``sac``)."""
    from stable_baselines3 import PPO, SAC

    table = {"ppo": PPO, "sac": SAC}
    try:
        return table[name.lower()]
    except KeyError:
        raise PolicyError(f"unknown algorithm {name!r}; expected one of {ALGOS}") from None


def residual_to_action(pt, p_req_w: float, residual, span_w: float) -> np.ndarray:
    """The environment's action for the genset command P_gen = P_req + r · span_w.

    The residual parametrization (r in [-1, 1]) centres a learned policy on power
    following: r = 0 makes the genset follow the demand. The command is clipped into
    [P_gen,min, P_gen,max], the genset's range, before it is mapped to the action.
    """
    r = float(np.asarray(residual, dtype=float).reshape(-1)[0])
    amap = pt.action_map
    a = float(amap.action(amap.residual_p_gen(r, p_req_w, span_w)))
    return np.array([min(max(a, -1.0), 1.0)], dtype=np.float32)


def soc_feedback(soc: float, soc_initial: float, remaining: float, band) -> float:
    """The charge-sustaining centre of the residual, in units of the span.

    (SOC_0 − SOC) / b(τ), with b(τ) = b_end + (b_start − b_end) · τ and τ the fraction of
    the mission remaining (the observation's last entry): with r in [-1, 1] added to it,
    the command cannot hold SOC further than b(τ) from SOC_0 (there the centre reaches
    ±1 and no residual moves the genset off charge-sustaining), so the band narrows from
    b_start to b_end at the end of the mission (docs/modelling.md §10.6).
    """
    b_start, b_end = float(band[0]), float(band[1])
    b = b_end + (b_start - b_end) * min(max(float(remaining), 0.0), 1.0)
    return (float(soc_initial) - float(soc)) / b


class ResidualAction(gym.Wrapper):
    """Training wrapper: the agent's action is the residual r of :func:`residual_to_action`,
    centred on :func:`soc_feedback` when ``band`` is given."""

    def __init__(self, env, span_w: float, band=None):
        super().__init__(env)
        if not span_w > 0.0:
            raise PolicyError(f"residual span must be positive; got {span_w} W")
        self.span_w = float(span_w)
        self.band = check_band(band)
        self._obs: np.ndarray | None = None
        self._soc0 = 0.0

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._obs, self._soc0 = obs, float(info["soc_initial"])
        return obs, info

    def step(self, action):
        u: Any = self.env.unwrapped  # an ExergyHEVEnv
        r = float(np.asarray(action, dtype=float).reshape(-1)[0])
        if self.band is not None and self._obs is not None:
            r += soc_feedback(float(self._obs[0]), self._soc0, float(self._obs[-1]), self.band)
        out = self.env.step(residual_to_action(u.pt, u.p_req_w, r, self.span_w))
        self._obs = out[0]
        return out


def check_band(band):
    """``None`` or a (b_start, b_end) pair with b_start >= b_end > 0, as floats."""
    if band is None:
        return None
    try:
        b_start, b_end = (float(x) for x in band)
    except (TypeError, ValueError):
        raise PolicyError(f"soc_feedback_band must be a pair (start, end); got {band!r}") from None
    if not (b_start >= b_end > 0.0):
        raise PolicyError(f"soc_feedback_band needs start >= end > 0; got {band!r}")
    return (b_start, b_end)


def shipped_policy_dir(algo: str, objective: str) -> Path:
    """Where the shipped model of ``algo`` for ``objective`` lives."""
    return SHIPPED_DIR / f"{algo.lower()}-{objective}"


class RLPolicy(Policy):
    """A trained stable-baselines3 model acting on the environment's observation.

    Args:
        path: the policy folder, or its ``model.zip``.
        deterministic: act with the mean (PPO) or mode (SAC) of the policy.
        algo: ``ppo`` or ``sac``; read from ``meta.json`` when left out.
    """

    def __init__(self, path: str | Path, deterministic: bool = True, algo: str | None = None):
        p = Path(path)
        folder = p.parent if p.suffix == ".zip" else p
        model_file = p if p.suffix == ".zip" else p / "model.zip"
        if not model_file.is_file():
            raise PolicyError(f"no trained model at {model_file}")
        meta_file = folder / "meta.json"
        self.meta: dict[str, Any] = json.loads(meta_file.read_text()) if meta_file.is_file() else {}
        algo = algo or self.meta.get("algo")
        if algo is None:
            raise PolicyError(f"{model_file}: name the algorithm (no meta.json beside it)")
        self.algo = algo.lower()
        self.name = self.meta.get("name", self.algo)
        self.objective = self.meta.get("objective", "fuel")
        self.model = load_algo(self.algo).load(model_file, device="cpu")
        self.obs_norm = None
        norm_file = folder / "vecnormalize.pkl"
        if norm_file.is_file():
            with norm_file.open("rb") as f:
                self.obs_norm = pickle.load(f)  # our own VecNormalize statistics
        self.deterministic = bool(deterministic)
        self.path: Path | None = model_file
        self.residual_span_w = self.meta.get("residual_span_w")
        self.band = check_band(self.meta.get("soc_feedback_band"))
        self.pt = None
        self._soc0: float | None = None

    @classmethod
    def from_model(cls, model, obs_norm=None, name: str = "rl", objective: str = "fuel",
                   residual_span_w: float | None = None, pt=None, band=None):  # fmt: skip
        """Wrap a model in memory (used during training by the evaluation callback)."""
        self = cls.__new__(cls)
        self.model, self.obs_norm = model, obs_norm
        self.meta, self.algo, self.name, self.objective = {}, "", name, objective
        self.deterministic, self.path = True, None
        self.residual_span_w, self.pt = residual_span_w, pt
        self.band, self._soc0 = check_band(band), None
        return self

    def reset(self, *, seed: int | None = None) -> None:
        self._soc0 = None  # SOC_0: the SOC the first step sees

    def bind(self, pt) -> RLPolicy:
        """Give the policy the powertrain it acts on (needed by the residual action)."""
        self.pt = pt
        return self

    def act(self, inp: PolicyInput) -> np.ndarray:
        if inp.obs is None:
            raise PolicyError(f"{self.name}: a learned policy needs the environment's observation")
        obs = np.asarray(inp.obs, dtype=np.float32)
        if self.obs_norm is not None:
            obs = self.obs_norm.normalize_obs(obs)
        action, _ = self.model.predict(obs, deterministic=self.deterministic)
        a = np.clip(np.asarray(action, dtype=np.float32).reshape(1), -1.0, 1.0)
        if self.residual_span_w:
            if self.pt is None:
                raise PolicyError(f"{self.name}: residual actions need bind(powertrain) first")
            r = float(a[0])
            if self.band is not None:
                if inp.k == 0 or self._soc0 is None:
                    self._soc0 = float(inp.soc)
                r += soc_feedback(inp.soc, self._soc0, float(inp.obs[-1]), self.band)
            return residual_to_action(self.pt, inp.p_req_w, r, self.residual_span_w)
        return a

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), "algo": self.algo, "path": str(self.path)}
