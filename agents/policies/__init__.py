"""Online energy/exergy management policies sharing one interface (:mod:`.interface`).

Rule-based (:mod:`.rule_based`), ECMS and adaptive ECMS (:mod:`.ecms`), model-predictive
control over a preview of the mission (:mod:`.mpc`, its per-step DP in :mod:`.horizon`)
and learned policies loaded from stable-baselines3 models (:mod:`.rl`); the commands they
choose among (:mod:`.candidates`) and one episode recorded as a trajectory
(:mod:`.rollout`).
"""

from agents.policies.interface import Policy, PolicyError, PolicyInput
from agents.policies.rollout import Trajectory, replay, simulate

__all__ = ["Policy", "PolicyError", "PolicyInput", "Trajectory", "replay", "simulate"]
