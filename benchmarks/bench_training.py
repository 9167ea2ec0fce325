"""Training to the target: steps and time for PPO and SAC to come within 3 % of the DP.

Prints, for heat exergy on munson-slope (the hardest objective for the learned policies,
docs/modelling.md §10.6), with the shipped hyperparameters (configs/agents/{ppo,sac}.yaml)
and the reference-grid DP: the gap of the action map alone (r held at 0, the untrained
starting point, run in the same process), then each algorithm's gap at every evaluation
of a short training run, and the first environment step count and wall time (training
plus the evaluations) at which the gap is at most ``TARGET_PCT``. One torch thread, as
in ``exms train``. A figure, not a pass/fail.
"""

from __future__ import annotations

import tempfile
import time

TARGET_PCT = 3.0
OBJECTIVE, MISSION = "heat_exergy", "munson-slope"
MISSIONS = ["munson-slope", *(f"random-{i}" for i in range(1, 9))]
RUNS = {"ppo": (24576, 4096), "sac": (8000, 2000)}  # (timesteps, evaluation every)


def _map_alone_gap(pt, dp_cost: float) -> tuple[float, float]:
    """The gap and SOC_f of the shipped action map with r held at 0 (``rl_prior``)."""
    from agents.policies import action_maps
    from agents.policies.rollout import make_env, simulate
    from agents.train import load_hyperparams
    from exms_gym.soc_correction import SocCorrection

    amap = action_maps.from_hyperparams(load_hyperparams("ppo"), OBJECTIVE)
    if amap is None:
        raise SystemExit("configs/agents/ppo.yaml sets no action_map")
    tr = simulate(action_maps.MapPolicy(pt, amap), make_env(pt, MISSION))
    j = float(SocCorrection.from_powertrain(pt).corrected(tr.objective_value, tr.soc_final,
                                                          tr.soc[0]))  # fmt: skip
    return 100.0 * (j - dp_cost) / dp_cost, tr.soc_final


def main() -> None:
    from agents.evaluate import dp_reference
    from agents.train import train
    from exms_gym.powertrain import Powertrain

    pt = Powertrain(objective=OBJECTIVE)
    dp_cost = dp_reference(pt, MISSION, "reference").soc_corrected
    gap0, soc0 = _map_alone_gap(pt, dp_cost)
    print(f"{OBJECTIVE} on {MISSION}, reference-grid DP; the action map alone (r = 0): "
          f"{gap0:+.2f} %, SOC_f {soc0:.3f}")  # fmt: skip
    for algo, (steps, every) in RUNS.items():
        with tempfile.TemporaryDirectory() as out:
            t0 = time.perf_counter()
            meta = train(algo, OBJECTIVE, out, missions=MISSIONS, timesteps=steps,
                         eval_mission=MISSION, eval_freq=every, progress_bar=False,
                         tensorboard=False, checkpoint_freq=0)  # fmt: skip
            wall = time.perf_counter() - t0
        hist = meta["eval_history"]
        first = next((h for h in hist if h["gap_to_dp_pct"] <= TARGET_PCT), None)
        gaps = ", ".join(f"{h['gap_to_dp_pct']:+.2f}" for h in hist)
        reached = (f"<= {TARGET_PCT:g} % first at {first['timesteps']:,.0f} steps, about "
                   f"{wall * first['timesteps'] / meta['timesteps']:.0f} s of this run's "
                   f"{wall:.0f} s" if first else f"never <= {TARGET_PCT:g} % in {steps:,} steps")  # fmt: skip
        print(f"  {algo}: {meta['steps_per_s']:,.0f} steps/s; gap at each evaluation "
              f"(every {every:,} steps) {gaps} %; {reached}; best minus map alone "
              f"{min(h['gap_to_dp_pct'] for h in hist) - gap0:+.2f} points")  # fmt: skip


if __name__ == "__main__":
    main()
