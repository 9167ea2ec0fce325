"""The batched ``ExergyHEV-v0``: N environments stepped by one compiled kernel.

:class:`ExergyHEVVectorEnv` holds the N states in one array and advances them with the
kernel of :mod:`exms_gym.env_kernel` (the same arithmetic as N :class:`ExergyHEVEnv`), with no
per-environment Python in :meth:`step` except to restart the environments whose episode
ended (Gymnasium's next-step autoreset). Environment ``i`` draws its mission and initial
SOC from its own generator, seeded ``seed + i`` like :class:`gymnasium.vector.SyncVectorEnv`
seeds its sub-environments, so that the batch equals N single environments seeded
``seed, seed + 1, ...`` step for step. ``max_episode_steps`` (given by
``gymnasium.make_vec`` from the registration) truncates as ``TimeLimit`` would.

>>> import gymnasium as gym, exms_gym, numpy as np
>>> envs = gym.make_vec("ExergyHEV-v0", num_envs=4, vectorization_mode="vector_entry_point")
>>> obs, info = envs.reset(seed=0)
>>> obs.shape
(4, 9)
>>> obs, reward, terminated, truncated, info = envs.step(np.zeros((4, 1), np.float32))
>>> reward.shape, bool(terminated.any())
((4,), False)
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from exms_gym.actions import ACTION_TOL, is_real, is_real_array
from exms_gym.env_core import EnvCore
from exms_gym.env_kernel import INFO_KEYS, N_OUT, N_STATE, OUT_REWARD, S_K, S_N

__all__ = ["ExergyHEVVectorEnv"]


def _dtype_name(values: Any) -> str:
    try:
        return str(np.asarray(values).dtype)
    except ValueError:
        return "ragged"


class ExergyHEVVectorEnv(VectorEnv):
    """N ``ExergyHEV-v0`` environments in one array (arguments as :class:`ExergyHEVEnv`).

    Args:
        num_envs: the batch size N (>= 1).
        max_episode_steps: truncation after this many steps (``None``: none).
        **kwargs: the environment's arguments (``objective``, ``missions``, ...).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, max_episode_steps: int | None = None,
                 render_mode: str | None = None, **kwargs):  # fmt: skip
        if not is_real(num_envs) or not isinstance(num_envs, int | np.integer) or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if max_episode_steps is not None and (
            not is_real(max_episode_steps)
            or not isinstance(max_episode_steps, int | np.integer)
            or max_episode_steps < 1
        ):
            raise ValueError(f"max_episode_steps must be an integer >= 1 or None, got "
                             f"{max_episode_steps!r}")  # fmt: skip
        if render_mode is not None:
            raise ValueError("the vector environment does not render; use ExergyHEVEnv")
        kwargs.pop("exergy_terms", None)
        self.core = EnvCore(**kwargs)
        self.num_envs = int(num_envs)
        self.max_episode_steps = max_episode_steps
        self.render_mode = None
        self.single_observation_space = self.core.observation_space
        self.single_action_space = self.core.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        n = self.num_envs
        self._st = np.zeros((n, N_STATE))
        self._cmd = np.zeros(n)
        self._skip = np.zeros(n, np.bool_)
        self._out = np.zeros((n, N_OUT))
        self._obs = np.zeros((n, self.core.n_obs), np.float32)
        self._done = np.zeros(n, np.bool_)
        self._rngs = [seeding.np_random(None)[0] for _ in range(n)]
        self._started = False

    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict[str, Any] | None = None):  # fmt: skip
        n = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif is_real(seed) and isinstance(seed, int | np.integer):
            seeds = [int(seed) + i for i in range(n)]
        elif isinstance(seed, list | tuple) and all(
            s is None or (is_real(s) and isinstance(s, int | np.integer)) for s in seed
        ):
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"seed must be an int or a list of {n} seeds, got {len(seeds)}")
        else:
            raise ValueError(f"seed must be None, an int or a list of {n} ints, got {seed!r}")
        if options is not None and not isinstance(options, Mapping):
            raise ValueError(f"options must be None or a mapping, got {options!r}")
        unknown = sorted(set(options or {}) - {"reset_mask"})
        if unknown:
            raise ValueError(f"unknown reset options {unknown}; expected 'reset_mask'")
        mask = None if options is None else options.get("reset_mask")
        mask = np.ones(n, np.bool_) if mask is None else np.asarray(mask, np.bool_)
        if mask.shape != (n,):
            raise ValueError(f"reset_mask must have shape ({n},), got {mask.shape}")
        for i in np.flatnonzero(mask):
            if seeds[i] is not None or not self._started:
                self._rngs[i] = seeding.np_random(seeds[i])[0]
            self.core.draw_start(self._rngs[i], self._st[i])
        self._done[mask] = False
        self._started = True
        self.core.observe(self._st, self._obs)
        return self._obs.copy(), {}

    def step(self, actions):
        if not self._started:
            raise RuntimeError("call reset() before step()")
        if not is_real_array(actions):
            raise ValueError(f"actions must be real numbers, got {_dtype_name(actions)} values")
        a = np.asarray(actions, dtype=np.float64).reshape(-1)
        if a.shape != (self.num_envs,):
            raise ValueError(f"actions must have shape ({self.num_envs}, 1), got "
                             f"{np.shape(actions)}")  # fmt: skip
        bad = ~np.isfinite(a) | (np.abs(a) > 1.0 + ACTION_TOL)
        if bad.any():
            first = int(np.argmax(bad))
            raise ValueError(f"action {a[first]} of environment {first} is outside the action space "
                             "[-1, 1] or not finite")  # fmt: skip
        restart = self._done.copy()
        if restart.any():
            for i in np.flatnonzero(restart):
                self.core.draw_start(self._rngs[i], self._st[i])
        a = np.clip(a, -1.0, 1.0)
        self._cmd[:] = self.core.action_map.p_batt(a, self.core.p_req_w(self._st))
        self.core.step(self._st, self._cmd, restart, self._out, self._obs)
        if restart.any():
            self._out[restart] = 0.0
            self.core.observe(self._st, self._obs)
        k = self._st[:, S_K]
        terminated = (k >= self._st[:, S_N]) & ~restart
        if self.max_episode_steps is None:
            truncated = np.zeros(self.num_envs, np.bool_)
        else:
            truncated = (k >= self.max_episode_steps) & ~restart
        self._done = terminated | truncated
        cols = self._out.T.copy()
        info: dict[str, Any] = dict(zip(INFO_KEYS, cols[1:], strict=True))
        valid = ~restart
        for key in INFO_KEYS:
            info["_" + key] = valid
        return self._obs.copy(), cols[OUT_REWARD], terminated, truncated, info

    def close_extras(self, **kwargs) -> None:
        pass
