"""Speed of the online policies and of RL training (figures, not pass/fail).

Prints, on ``munson-slope`` with the fuel objective: the wall time of one episode of each
model-based policy (steps/s), of the ECMS bisection, and PPO's training steps/s over a
short run (one torch thread, as in ``exms train``).
"""

from __future__ import annotations

import tempfile
import time


def main() -> None:
    from agents.policies.ecms import ECMS, AdaptiveECMS, tune_ecms
    from agents.policies.rollout import make_env, simulate
    from agents.policies.rule_based import PowerFollower, Thermostat
    from agents.train import train
    from exms_gym.powertrain import Powertrain

    pt = Powertrain(objective="fuel")
    env = make_env(pt, "munson-slope")
    for pol in (Thermostat(pt), PowerFollower(pt), ECMS(pt, 1.0), AdaptiveECMS(pt)):
        t0 = time.perf_counter()
        tr = simulate(pol, env)
        dt = time.perf_counter() - t0
        print(
            f"{pol.name:>15}: {tr.t_s.size} steps in {dt:.2f} s ({tr.t_s.size / dt:,.0f} steps/s)"
        )
    t0 = time.perf_counter()
    tun = tune_ecms(pt, "munson-slope")
    print(f"ECMS bisection: {len(tun.history)} episodes in {time.perf_counter() - t0:.1f} s, "
          f"s = {tun.s:.4f}, SOC_f = {tun.trajectory.soc_final:.4f}")  # fmt: skip
    with tempfile.TemporaryDirectory() as out:
        meta = train("ppo", "fuel", out, timesteps=8192, eval_freq=0, progress_bar=False,
                     tensorboard=False, checkpoint_freq=0)  # fmt: skip
    print(f"PPO training: {meta['timesteps']} steps at {meta['steps_per_s']:,.0f} steps/s")


if __name__ == "__main__":
    main()
