"""Training runs end to end, saves, loads, evaluates, resumes; the same seed, the same model."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from agents.train import TrainError, _literal, load_hyperparams, train

HP = """
ExergyHEV-v0:
  n_timesteps: 256
  policy: "MlpPolicy"
  n_envs: 2
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  n_steps: 64
  batch_size: 64
  n_epochs: 2
  policy_kwargs: "dict(net_arch=[16, 16])"
  action_map: {kind: residual, span_kw: 60}
"""


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    folder = tmp_path_factory.mktemp("train")
    t = np.arange(101.0)
    v = 10.0 * np.clip(np.minimum(t / 15.0, (100.0 - t) / 15.0), 0.0, 1.0)
    pd.DataFrame({"time_s": t, "speed_mps": v, "grade": 0.0 * t}).to_csv(
        folder / "short.csv", index=False
    )
    (folder / "ppo.yaml").write_text(HP)
    return folder


def _run(setup, out, **kw):
    return train("ppo", "fuel", out, missions=[str(setup / "short.csv")], seed=3,
                 hyperparams=setup / "ppo.yaml", eval_freq=0, progress_bar=False,
                 tensorboard=False, checkpoint_freq=128, **kw)  # fmt: skip


def test_shipped_configs_parse():
    for algo in ("ppo", "sac"):
        hp = load_hyperparams(algo)
        assert hp["n_timesteps"] > 0 and hp["policy"] == "MlpPolicy"
        assert isinstance(hp["policy_kwargs"], dict)
        assert hp["normalize"]["norm_obs"] is True


def test_rl_zoo_strings_are_parsed_safely():
    import torch.nn as nn

    assert _literal("dict(net_arch=[64, 64], activation_fn=nn.Tanh)", "x") == {
        "net_arch": [64, 64],
        "activation_fn": nn.Tanh,
    }
    with pytest.raises(TrainError, match="unsupported"):
        _literal("__import__('os').system('true')", "x")


def test_train_save_load_evaluate_resume_and_determinism(setup):
    from agents.policies.rl import RLPolicy
    from agents.policies.rollout import make_env, simulate
    from exms_gym.powertrain import Powertrain

    a, b = setup / "a", setup / "b"
    meta = _run(setup, a)
    _run(setup, b)
    for f in ("model.zip", "vecnormalize.pkl", "meta.json"):
        assert (a / f).is_file()
    assert any((a / "checkpoints").iterdir())
    saved = json.loads((a / "meta.json").read_text())
    assert saved["seed"] == 3 and saved["timesteps"] == meta["timesteps"] >= 256
    assert saved["steps_per_s"] > 0

    pt = Powertrain(objective="fuel")
    pa, pb = RLPolicy(a).bind(pt), RLPolicy(b).bind(pt)
    assert pa.amap is not None and pa.amap.span_w == 60e3
    wa = [p.detach().numpy() for p in pa.model.policy.parameters()]
    wb = [p.detach().numpy() for p in pb.model.policy.parameters()]
    assert all(np.array_equal(x, y) for x, y in zip(wa, wb, strict=True))

    env = make_env(pt, str(setup / "short.csv"))
    ta, tb = simulate(pa, env), simulate(pb, env)
    assert np.all(np.abs(ta.action) <= 1.0)
    assert np.array_equal(ta.action, tb.action)
    assert pt.soc_min - 1e-9 <= ta.soc.min() and ta.soc.max() <= pt.soc_max + 1e-9

    more = _run(setup, a, resume=True, timesteps=128)
    assert more["timesteps"] > meta["timesteps"]


def test_the_progress_bar_counts_to_the_steps_the_run_makes(setup, monkeypatch):
    """PPO makes whole rollouts (n_steps on each of n_envs): 200 steps asked are 256 made,
    and the bar ends at 256 of 256 (SB3's own bar showed 256/200). Without tensorboard the
    run leaves no empty SB3 log folder in the temporary folder."""
    from types import SimpleNamespace

    import agents.train as tr

    ppo, sac = SimpleNamespace(n_envs=2, n_steps=64), SimpleNamespace(n_envs=2)
    assert [tr.planned_steps(ppo, t) for t in (1, 128, 129, 200)] == [128, 128, 256, 256]
    assert [tr.planned_steps(sac, t) for t in (1, 100, 101)] == [2, 100, 102]
    seen = {}
    end = tr._Progress._on_training_end

    def record(self):
        seen.update(total=self.pbar.total, n=self.pbar.n)
        end(self)

    monkeypatch.setattr(tr._Progress, "_on_training_end", record)
    import tempfile

    scratch = setup / "scratch"  # where SB3 makes a log folder unless given a logger
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    meta = train("ppo", "fuel", setup / "bar", missions=[str(setup / "short.csv")], seed=3,
                 hyperparams=setup / "ppo.yaml", eval_freq=0, progress_bar=True,
                 tensorboard=False, checkpoint_freq=0, timesteps=200)  # fmt: skip
    assert meta["timesteps"] == 256
    assert seen == {"total": 256, "n": 256}
    assert not list(scratch.glob("SB3-*"))  # no tensorboard asked: no log folder of SB3


def test_bad_arguments_are_refused(setup):
    with pytest.raises(TrainError, match="objective"):
        train("ppo", "speed", setup / "x", hyperparams=setup / "ppo.yaml")
    with pytest.raises(TrainError, match="resume"):
        train("ppo", "fuel", setup / "empty", hyperparams=setup / "ppo.yaml", resume=True,
              missions=[str(setup / "short.csv")], eval_freq=0)  # fmt: skip
