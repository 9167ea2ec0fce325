"""Speed of ExergyHEV-v0, best of three runs, every ratio from the same process.

- The vector environment with N environments against N single :class:`ExergyHEVEnv`
  stepped one after the other in a Python loop: the same seeds, the same actions, the
  same number of steps (environment steps per second, and their ratio). Both are built
  directly, without Gymnasium's wrappers, and the final observations are compared to
  show that they did the same work.
- Context: one environment against CartPole-v1, both made with ``gymnasium.make`` (the
  same wrappers), per step (issue 5's target: at most 3x CartPole's step time).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import exms_gym
from benchmarks.timing import best_of, rate

REPEAT = 3
NUM_ENVS = 256
VEC_STEPS = 500  # steps of every environment per run (episodes are 1,800 steps)
CONTEXT_STEPS = 20_000


def _per_step_s(env, action, n: int) -> float:
    """Seconds per step of ``n`` steps of a made environment (restarted when it ends)."""

    def run():
        for _ in range(n):
            _, _, te, tr, _ = env.step(action)
            if te or tr:
                env.reset()

    env.reset(seed=0)
    for _ in range(200):  # warm-up (compilation, caches)
        _, _, te, tr, _ = env.step(action)
        if te or tr:
            env.reset()
    return best_of(run, REPEAT) / n


def bench_vector(num: int = NUM_ENVS, steps: int = VEC_STEPS, seed: int = 0) -> dict:
    from exms_gym.env import ExergyHEVEnv
    from exms_gym.vector_env import ExergyHEVVectorEnv

    vec = ExergyHEVVectorEnv(num_envs=num)
    singles = [ExergyHEVEnv() for _ in range(num)]
    space = singles[0].action_space
    actions = np.random.default_rng(seed).uniform(space.low, space.high, (steps, num, 1))
    actions = actions.astype(np.float32)
    last: dict[str, np.ndarray] = {}

    def reset_vec():
        vec.reset(seed=seed)

    def reset_singles():
        for i, env in enumerate(singles):
            env.reset(seed=seed + i)

    def run_vec():
        for k in range(steps):
            obs = vec.step(actions[k])[0]
        last["vec"] = obs

    def run_singles():
        obs: list[np.ndarray] = [np.empty(0)] * num
        for k in range(steps):
            a = actions[k]
            for i, env in enumerate(singles):
                o, _, te, tr, _ = env.step(a[i])
                if te or tr:
                    o, _ = env.reset()
                obs[i] = o
        last["singles"] = np.stack(obs)

    for reset, run in ((reset_vec, run_vec), (reset_singles, run_singles)):
        reset()
        run()  # warm-up (compilation, caches)
    vec_s = best_of(run_vec, REPEAT, setup=reset_vec)
    singles_s = best_of(run_singles, REPEAT, setup=reset_singles)
    same = bool(np.array_equal(last["vec"], last["singles"]))
    return {"num": num, "steps": steps, "vec_s": vec_s, "singles_s": singles_s, "same": same}


def main() -> None:
    v = bench_vector()
    n_steps = v["num"] * v["steps"]
    vec, one = rate(n_steps, v["vec_s"]), rate(n_steps, v["singles_s"])
    print(f"{v['num']} environments x {v['steps']} steps, same seeds and actions, best of "
          f"{REPEAT} (final observations identical: {v['same']}):")  # fmt: skip
    print(f"  vector env x{v['num']}:        {vec:12,.0f} env steps/s "
          f"({v['vec_s'] / v['steps'] * 1e6:.0f} us per batch step)")  # fmt: skip
    print(f"  {v['num']} single envs, looped: {one:12,.0f} env steps/s "
          f"({v['singles_s'] / n_steps * 1e6:.2f} us per env step)")  # fmt: skip
    print(f"  speed-up of the vector env over the loop: {vec / one:.1f}x")

    cart = _per_step_s(gym.make("CartPole-v1"), 1, CONTEXT_STEPS)
    hev = _per_step_s(gym.make(exms_gym.ENV_ID), np.array([-0.3], np.float32), CONTEXT_STEPS)
    print(f"context, gymnasium.make, {CONTEXT_STEPS:,} steps, best of {REPEAT}:")
    print(f"  CartPole-v1   {cart * 1e6:8.2f} us/step  {1 / cart:12,.0f} steps/s")
    print(f"  ExergyHEV-v0  {hev * 1e6:8.2f} us/step  {1 / hev:12,.0f} steps/s")
    print(f"  ratio ExergyHEV / CartPole step time: {hev / cart:.2f} (target <= 3)")


if __name__ == "__main__":
    main()
