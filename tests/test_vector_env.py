"""The batched environment equals N single environments step for step."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import exms_gym
from exms_gym.env import ExergyHEVEnv
from exms_gym.env_kernel import INFO_KEYS
from exms_gym.powertrain import Powertrain
from exms_gym.vector_env import ExergyHEVVectorEnv


@pytest.fixture(scope="module")
def pt():
    return Powertrain(objective="heat_exergy")


@pytest.fixture(scope="module")
def short_csv(tmp_path_factory):
    t = np.arange(26.0)
    path = tmp_path_factory.mktemp("cycles") / "short.csv"
    rows = "\n".join(f"{a:g},{min(a, 10.0):g},0.03" for a in t)
    path.write_text("time_s,speed_mps,grade\n" + rows + "\n")
    return path


def test_vector_equals_single_envs_with_autoreset(pt, short_csv):
    n = 5
    kw = dict(objective="heat_exergy", missions=["munson", str(short_csv)],
              soc_initial=(0.5, 0.7), powertrain=pt)  # fmt: skip
    venv = ExergyHEVVectorEnv(num_envs=n, max_episode_steps=60, **kw)
    singles = [gym.wrappers.TimeLimit(ExergyHEVEnv(**kw), 60) for _ in range(n)]
    obs_v, _ = venv.reset(seed=11)
    obs_s = np.stack([e.reset(seed=11 + i)[0] for i, e in enumerate(singles)])
    np.testing.assert_array_equal(obs_v, obs_s)
    rng = np.random.default_rng(0)
    done = np.zeros(n, bool)
    ended = 0
    for _ in range(130):
        a = rng.uniform(-1, 1, (n, 1)).astype(np.float32)
        obs_v, r_v, te_v, tr_v, info_v = venv.step(a)
        for i, e in enumerate(singles):
            if done[i]:  # next-step autoreset, as SyncVectorEnv does
                o, _ = e.reset()
                r, te, tr = 0.0, False, False
            else:
                o, r, te, tr, info = e.step(a[i])
                for key in ("soc", "t_gen_c", "cost", "p_batt_w", "soc_correction"):
                    assert info_v[key][i] == info[key]
            np.testing.assert_array_equal(obs_v[i], o)
            assert (r_v[i], te_v[i], tr_v[i]) == (r, te, tr)
            done[i] = te or tr
        ended += int(done.sum())
    assert ended > 0  # episodes ended and restarted within the run
    assert set(INFO_KEYS) <= set(info_v)


def test_make_vec_entry_point():
    envs = gym.make_vec(exms_gym.ENV_ID, num_envs=3, vectorization_mode="vector_entry_point")
    assert isinstance(envs.unwrapped, ExergyHEVVectorEnv)
    assert envs.unwrapped.max_episode_steps == 1800
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (3, envs.single_observation_space.shape[0])
    with pytest.raises(ValueError, match="action"):
        envs.step(np.full((3, 1), np.nan, np.float32))


def test_bad_arguments(pt):
    with pytest.raises(ValueError, match="num_envs"):
        ExergyHEVVectorEnv(num_envs=0, objective="heat_exergy", powertrain=pt)
    with pytest.raises(ValueError, match="unknown objective"):
        ExergyHEVVectorEnv(num_envs=2, objective="nope")
