"""The interface every online strategy shares: what a policy sees, and what it returns.

A policy maps what it sees at step k to the action of ``ExergyHEV-v0``: a genset power
command ``a`` in [-1, 1] (the environment's action map, :class:`exms_gym.actions.
ActionMap`); the battery supplies the rest, P_batt = P_req − P_gen (Eq. 1).

What a policy sees is :class:`PolicyInput`: the environment's observation vector
(``obs``, what a learned policy reads) and the physical state behind it (SOC, T_gen,
present demand P_req, time), which the model-based policies (rule-based, ECMS) read.
Nothing in :class:`PolicyInput` looks ahead beyond what the environment's observation
holds. One policy looks ahead by design: model-predictive control
(:mod:`agents.policies.mpc`) is built for a mission and reads the demand of the next
``horizon_s`` seconds from it (a perfect preview, or a noisy one), the one way a policy of
the bench sees the future; ``mpc_dp`` reads the offline DP's cost-to-go as well, and is
no online result.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Policy", "PolicyError", "PolicyInput"]


class PolicyError(RuntimeError):
    """A policy cannot act: no feasible command at the present state, or bad input."""


@dataclass(frozen=True)
class PolicyInput:
    """What a policy sees at step ``k`` (SI units).

    Attributes:
        k: step index (0-based) within the mission.
        t_s: time since the start of the mission.
        soc: state of charge at the start of the step.
        t_gen_c: generator temperature at the start of the step.
        p_req_w: electrical bus demand of the step (Eq. 1).
        dt_s: step length.
        obs: the environment's observation vector, where the policy runs in it.
    """

    k: int
    t_s: float
    soc: float
    t_gen_c: float
    p_req_w: float
    dt_s: float = 1.0
    obs: np.ndarray | None = None


class Policy(ABC):
    """An online strategy: ``reset`` at the start of a mission, then ``act`` each step.

    ``act`` returns the environment's action, a float32 array of shape (1,) in [-1, 1].
    """

    name: str = "policy"
    objective: str = "fuel"

    def reset(self, *, seed: int | None = None) -> None:  # noqa: B027 - optional hook
        """Forget everything from a previous mission (stateless policies need nothing)."""

    @abstractmethod
    def act(self, inp: PolicyInput) -> np.ndarray:
        """The action for this step."""

    def describe(self) -> dict[str, Any]:
        """The policy's settings, for reports."""
        return {"name": self.name, "objective": self.objective}
