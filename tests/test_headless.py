"""The environment checkers pass with their default arguments on a machine without a
display (a cluster node): ``render_mode="human"`` warns and draws off-screen there."""

from __future__ import annotations

import os
import subprocess
import sys

CHECK = """
import warnings
import gymnasium as gym
import matplotlib
import exms_gym  # registers ExergyHEV-v0
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

assert matplotlib.get_backend().lower() == "agg", matplotlib.get_backend()
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    check_env(gym.make("ExergyHEV-v0"))
    sb3_check_env(gym.make("ExergyHEV-v0").unwrapped)
    env = gym.make("ExergyHEV-v0", render_mode="human")
    env.reset(seed=0)
    env.step(env.action_space.sample())
    assert env.render() is None
    sb3_check_env(env.unwrapped)
    env.close()
headless = [w for w in caught if "no display" in str(w.message)]
assert headless, [str(w.message) for w in caught]
print("headless checks passed")
"""


def test_check_env_with_default_arguments_passes_without_a_display():
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["MPLBACKEND"] = "Agg"  # what matplotlib picks where there is no display
    res = subprocess.run([sys.executable, "-c", CHECK], env=env, capture_output=True,
                         text=True, timeout=600)  # fmt: skip
    assert res.returncode == 0, res.stdout + res.stderr
    assert "headless checks passed" in res.stdout
