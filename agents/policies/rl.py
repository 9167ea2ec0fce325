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

import numpy as np

from agents.policies import action_maps
from agents.policies.interface import Policy, PolicyError, PolicyInput
from exms_gym.config import shipped_path

__all__ = [
    "ALGOS",
    "SHIPPED_DIR",
    "RLPolicy",
    "load_algo",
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
        self.amap = action_maps.from_meta(self.meta)
        self.pt = None
        self._soc0: float | None = None

    @classmethod
    def from_model(cls, model, obs_norm=None, name: str = "rl", objective: str = "fuel",
                   amap: action_maps.ActionMap | None = None, pt=None):  # fmt: skip
        """Wrap a model in memory (used during training by the evaluation callback)."""
        self = cls.__new__(cls)
        self.model, self.obs_norm = model, obs_norm
        self.meta, self.algo, self.name, self.objective = {}, "", name, objective
        self.deterministic, self.path = True, None
        self.amap, self.pt, self._soc0 = amap, pt, None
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
        if self.amap is None:
            return a
        if self.pt is None:
            raise PolicyError(f"{self.name}: mapped actions need bind(powertrain) first")
        if inp.k == 0 or self._soc0 is None:
            self._soc0 = float(inp.soc)
        return self.amap.action(self.pt, inp, self._soc0, a)

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), "algo": self.algo, "path": str(self.path)}
