"""Speed of the online policies and of RL training (figures, not pass/fail).

Prints, on ``munson-slope`` with the fuel objective: the wall time of one episode of each
model-based policy (steps/s and ms per step) and of the ECMS bisection, best of three runs
after a warm-up; the MPC's ms per step (its default settings, configs/agents/mpc.yaml,
with a perfect and with a noisy preview) over the mission's first ``MPC_STEPS`` steps,
best of three after a warm-up, and against its horizon over the whole of munson-slope-aux40 (the
heaviest mission, the other settings the defaults, one run each); and PPO's training steps/s over one short run (one torch
thread, as in ``exms train``). No ratios: each figure stands alone.
"""

from __future__ import annotations

import tempfile

from benchmarks.timing import best_of, rate

REPEAT = 3
MPC_STEPS = 600  # a solve per step: a third of the mission keeps the benchmark short
MPC_NOISE = 0.2  # the noisy preview's relative error at 60 s ahead
MPC_HORIZONS_S = (30, 60, 120, 240, 360)  # the time per step against the horizon


def _first_steps(policy, env, steps: int) -> None:
    """``policy`` over the first ``steps`` steps of an episode of ``env``."""
    import numpy as np

    from agents.policies.interface import PolicyInput

    u = env.unwrapped
    obs, info = env.reset()
    policy.reset()
    soc, t_gen = info["soc"], info["t_gen_c"]
    for k in range(steps):
        a = policy.act(PolicyInput(k, float(k), soc, t_gen, u.p_req_w, 1.0, obs))
        obs, _, _, _, info = env.step(np.asarray(a, np.float32))
        soc, t_gen = info["soc"], info["t_gen_c"]


def main() -> None:
    from agents.policies.ecms import ECMS, AdaptiveECMS, tune_ecms
    from agents.policies.mpc import make_mpc
    from agents.policies.rollout import make_env, simulate
    from agents.policies.rule_based import PowerFollower, Thermostat
    from agents.train import train
    from exms_gym.powertrain import Powertrain

    pt = Powertrain(objective="fuel")
    env = make_env(pt, "munson-slope")
    print(f"one episode of munson-slope per policy, after a warm-up one, best of {REPEAT}:")
    for pol in (Thermostat(pt), PowerFollower(pt), ECMS(pt, 1.0), AdaptiveECMS(pt)):
        n = simulate(pol, env).t_s.size  # warm-up (compilation, caches)
        dt = best_of(lambda pol=pol: simulate(pol, env), REPEAT)
        print(f"  {pol.name:>15}: {n} steps in {dt:.3f} s ({rate(n, dt):,.0f} steps/s, "
              f"{1e3 * dt / n:.3f} ms/step)")  # fmt: skip
    print(f"the MPC over the first {MPC_STEPS} steps of munson-slope, after a warm-up, best of "
          f"{REPEAT}:")  # fmt: skip
    for noise in (0.0, MPC_NOISE):
        mpc = make_mpc("mpc", "munson-slope", "fuel", pt=pt, noise=noise)
        _first_steps(mpc, env, 30)  # warm-up (compilation)
        dt = best_of(lambda mpc=mpc: _first_steps(mpc, env, MPC_STEPS), REPEAT)
        s = mpc.describe()
        what = "perfect preview" if noise == 0.0 else f"noisy preview ({noise:g} at 60 s)"
        print(f"  {mpc.name:>15}: {1e3 * dt / MPC_STEPS:.1f} ms/step, horizon {s['horizon_s']:g} s "
              f"({s['fine_s']:g} s of 1 s stages, then {s['block_s']:g} s), {what}")  # fmt: skip
    heavy = make_env(pt, "munson-slope-aux40")
    print("the MPC against its horizon, perfect preview, the whole of munson-slope-aux40 "
          "(its hot part included), after a warm-up:")  # fmt: skip
    for h in MPC_HORIZONS_S:
        mpc = make_mpc("mpc", "munson-slope-aux40", "fuel", pt=pt, horizon_s=h)
        _first_steps(mpc, heavy, 30)
        n = int(heavy.unwrapped.core.mission_steps[0])
        dt = best_of(lambda mpc=mpc: simulate(mpc, heavy), 1)
        print(f"  horizon {h:>4} s: {1e3 * dt / n:.1f} ms/step (the solves alone "
              f"{1e3 * mpc.diagnostics['solve_s'] / n:.1f})")  # fmt: skip
    tun = tune_ecms(pt, "munson-slope")
    dt = best_of(lambda: tune_ecms(pt, "munson-slope"), REPEAT)
    print(f"ECMS bisection: {len(tun.history)} episodes in {dt:.2f} s (best of {REPEAT}), "
          f"s = {tun.s:.4f}, SOC_f = {tun.trajectory.soc_final:.4f}")  # fmt: skip
    with tempfile.TemporaryDirectory() as out:
        meta = train("ppo", "fuel", out, timesteps=8192, eval_freq=0, progress_bar=False,
                     tensorboard=False, checkpoint_freq=0)  # fmt: skip
    print(
        f"PPO training: {meta['timesteps']} steps at {meta['steps_per_s']:,.0f} steps/s "
        "(one short run, one torch thread)"
    )


if __name__ == "__main__":
    main()
