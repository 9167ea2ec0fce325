"""Speed of the online policies and of RL training (figures, not pass/fail).

Prints, on ``munson-slope`` with the fuel objective: the wall time of one episode of each
model-based policy (steps/s) and of the ECMS bisection, best of three runs after a
warm-up, and PPO's training steps/s over one short run (one torch thread, as in
``exms train``). No ratios: each figure stands alone.
"""

from __future__ import annotations

import tempfile

from benchmarks.timing import best_of, rate

REPEAT = 3


def main() -> None:
    from agents.policies.ecms import ECMS, AdaptiveECMS, tune_ecms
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
        print(f"  {pol.name:>15}: {n} steps in {dt:.3f} s ({rate(n, dt):,.0f} steps/s)")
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
