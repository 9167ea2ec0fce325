"""Speed of ExergyHEV-v0: one environment against CartPole-v1, and the batched one.

Targets (issue 5): one step no more than 3x CartPole-v1's step time, both made with
``gymnasium.make`` (the same wrappers) in the same process; the vector environment with
256 environments at least 500,000 environment steps per second.
"""

from __future__ import annotations

import time

import gymnasium as gym
import numpy as np

import exms_gym


def _per_step_s(env, action, n: int) -> float:
    env.reset(seed=0)
    for _ in range(200):  # warm-up (compilation, caches)
        _, _, te, tr, _ = env.step(action)
        if te or tr:
            env.reset()
    t = time.perf_counter()
    for _ in range(n):
        _, _, te, tr, _ = env.step(action)
        if te or tr:
            env.reset()
    return (time.perf_counter() - t) / n


def main() -> None:
    n = 20_000
    cart = _per_step_s(gym.make("CartPole-v1"), 1, n)
    hev = _per_step_s(gym.make(exms_gym.ENV_ID), np.array([-0.3], np.float32), n)
    print(f"CartPole-v1        {cart * 1e6:8.2f} us/step  {1 / cart:12,.0f} steps/s")
    print(f"ExergyHEV-v0       {hev * 1e6:8.2f} us/step  {1 / hev:12,.0f} steps/s")
    print(f"ratio ExergyHEV / CartPole step time: {hev / cart:.2f} (target <= 3)")

    num = 256
    envs = gym.make_vec(exms_gym.ENV_ID, num_envs=num, vectorization_mode="vector_entry_point")
    envs.reset(seed=0)
    a = np.full((num, 1), -0.3, np.float32)
    for _ in range(50):
        envs.step(a)
    steps = 2_000
    t = time.perf_counter()
    for _ in range(steps):
        envs.step(a)
    dt = time.perf_counter() - t
    rate = steps * num / dt
    print(f"vector env x{num}: {rate:12,.0f} env steps/s ({dt / steps * 1e6:.0f} us per batch "
          f"step); ratio to target 500,000: {rate / 5e5:.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
