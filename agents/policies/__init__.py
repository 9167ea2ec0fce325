"""Online energy/exergy management policies sharing one interface (:mod:`.base`).

Rule-based (:mod:`.rule_based`), ECMS and adaptive ECMS (:mod:`.ecms`) and learned
policies loaded from stable-baselines3 models (:mod:`.rl`).
"""

from agents.policies.base import (
    Policy,
    PolicyError,
    PolicyInput,
    Trajectory,
    action_to_p_gen,
    p_gen_to_action,
    simulate,
)

__all__ = [
    "Policy",
    "PolicyError",
    "PolicyInput",
    "Trajectory",
    "action_to_p_gen",
    "p_gen_to_action",
    "simulate",
]
