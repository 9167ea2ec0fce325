"""Train PPO or SAC on ``ExergyHEV-v0`` with stable-baselines3.

Hyperparameters come from ``configs/agents/<algo>.yaml`` in rl-zoo3's format: a mapping
keyed by environment id, with ``n_timesteps``, ``policy``, ``n_envs``, ``normalize``
(``true``, ``false`` or rl-zoo3's string ``"{'norm_obs': True, 'norm_reward': False}"``),
``policy_kwargs`` (rl-zoo3's string ``"dict(net_arch=[64, 64])"`` or a mapping) and any
keyword of the algorithm's constructor; plus ``env_kwargs`` for the environment and our
``action_map`` (ours, not rl-zoo3's): when set, the agent acts through
:class:`agents.policies.action_maps.MappedAction`, a residual on power following
(``kind: residual``) or the equivalence factor of ECMS (``kind: equivalence``), each centred
on a SOC feedback that holds the run charge-sustaining, and the saved policy applies the
same map (``meta.json``'s ``action_map``; :mod:`agents.policies.action_maps`).

A run writes into ``out``:

File | What
--- | ---
``model.zip``, ``vecnormalize.pkl`` | the final model and its observation normalization
``best/`` | the model with the smallest gap to the DP seen by the evaluation callback
``checkpoints/`` | ``CheckpointCallback`` snapshots (model, replay buffer for SAC, normalization)
``tb/`` | TensorBoard logs, with ``eval/gap_to_dp_pct`` from :class:`DPGapCallback`
``meta.json`` | algorithm, objective, missions, seed, hyperparameters, command, timings, gap

Determinism: ``torch.set_num_threads(1)``, the seed given to the algorithm (Python, numpy,
torch) and to each training environment (seed + rank), CPU device. The same seed and
command give the same model.
"""

from __future__ import annotations

import ast
import json
import shlex
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, ProgressBarCallback

from agents.inputs import InputError, prepare_out_dir
from agents.policies import action_maps
from agents.policies.interface import PolicyError
from agents.policies.rl import load_algo
from exms_gym import ENV_ID
from exms_gym.config import config_path, read_yaml

__all__ = ["DPGapCallback", "TrainError", "TrainInputError", "load_hyperparams", "train"]

AGENT_CONFIG_DIR = config_path("agents")


class TrainError(ValueError):
    """Bad training arguments or hyperparameter file."""


class TrainInputError(InputError, TrainError):
    """A bad argument of :func:`train`, named (``argument``)."""


# --- hyperparameters -------------------------------------------------------------------
def _literal(text: str, what: str) -> Any:
    """rl-zoo3 writes dicts as Python source (``dict(a=1)``, ``{'a': 1}``): parse safely."""
    try:
        node = ast.parse(text.strip(), mode="eval").body
    except SyntaxError as err:
        raise TrainError(f"{what}: cannot parse {text!r}: {err}") from None

    def ev(n: ast.AST | None) -> Any:
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id == "dict":
            if n.args:
                raise TrainError(f"{what}: dict() takes keywords only in {text!r}")
            return {kw.arg: ev(kw.value) for kw in n.keywords}
        if isinstance(n, ast.Dict):
            return {ev(k): ev(v) for k, v in zip(n.keys, n.values, strict=True)}
        if isinstance(n, ast.List | ast.Tuple):
            return [ev(e) for e in n.elts]
        if isinstance(n, ast.Constant):
            return n.value
        if isinstance(n, ast.UnaryOp) and isinstance(n.op, ast.USub):
            return -ev(n.operand)
        if isinstance(n, ast.Attribute) and isinstance(n.value, ast.Name) and n.value.id == "nn":
            import torch.nn as nn

            if not hasattr(nn, n.attr):
                raise TrainError(f"{what}: torch.nn has no {n.attr!r}")
            return getattr(nn, n.attr)
        raise TrainError(f"{what}: unsupported expression in {text!r}")

    return ev(node)


def load_hyperparams(algo: str, path: str | Path | None = None, env_id: str = ENV_ID):
    """The hyperparameters of ``algo`` for ``env_id`` (rl-zoo3 format), parsed."""
    file = Path(path) if path else AGENT_CONFIG_DIR / f"{algo}.yaml"
    if not file.is_file():
        raise TrainError(f"no hyperparameter file {file}")
    data = read_yaml(file.read_bytes(), file, TrainError) or {}
    if not isinstance(data, dict) or env_id not in data:
        keys = sorted(map(str, data)) if isinstance(data, dict) else type(data).__name__
        raise TrainError(f"{file}: no entry for {env_id!r} (found: {keys})")
    if not isinstance(data[env_id], dict):
        raise TrainError(f"{file}: {env_id} must be a mapping of hyperparameters")
    hp = dict(data[env_id])
    for key in ("n_timesteps", "policy"):
        if key not in hp:
            raise TrainError(f"{file}: {env_id} lacks {key!r}")
    if isinstance(hp.get("policy_kwargs"), str):
        hp["policy_kwargs"] = _literal(hp["policy_kwargs"], f"{file}: policy_kwargs")
    norm = hp.get("normalize", False)
    if isinstance(norm, str):
        norm = _literal(norm, f"{file}: normalize")
    if norm is True:
        norm = {"norm_obs": True, "norm_reward": False}
    hp["normalize"] = norm or {}
    hp["n_timesteps"] = int(float(hp["n_timesteps"]))
    hp["n_envs"] = int(hp.get("n_envs", 1))
    return hp


# --- environments ----------------------------------------------------------------------
def planned_steps(model: Any, total: int) -> int:
    """The environment steps ``model.learn(total)`` makes: whole rollouts of ``n_steps``
    on every environment for an on-policy algorithm (PPO), whole vector steps otherwise."""
    n_envs = int(model.n_envs)
    chunk = int(getattr(model, "n_steps", 1)) * n_envs
    return -(-int(total) // chunk) * chunk


class _Progress(ProgressBarCallback):
    """SB3's progress bar, counting to the steps the run makes (a PPO run of 4,096 steps on
    4 environments makes one rollout of 8,192, which SB3's own bar shows as 8,192/4,096)."""

    def __init__(self, planned: int):
        super().__init__()
        self.planned = planned

    def _on_training_start(self) -> None:
        import warnings

        from tqdm import TqdmExperimentalWarning  # type: ignore[import-untyped]
        from tqdm.rich import tqdm  # type: ignore[import-untyped]

        with warnings.catch_warnings():  # tqdm's rich bar calls itself experimental
            warnings.simplefilter("ignore", TqdmExperimentalWarning)
            self.pbar = tqdm(total=self.planned)


def make_train_env(objective: str, missions, n_envs: int, seed: int, env_kwargs: dict, pt=None,
                   amap: action_maps.ActionMap | None = None):  # fmt: skip
    """``n_envs`` single environments in a ``DummyVecEnv``, each seeded seed + rank."""
    import gymnasium as gym
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    import exms_gym  # noqa: F401
    from exms_gym.powertrain import Powertrain

    pt = pt or Powertrain(objective=objective, costs=env_kwargs.get("costs", "poly"))

    def factory(rank: int):
        def make():
            env = gym.make(ENV_ID, objective=objective, missions=missions, powertrain=pt,
                           max_episode_steps=10**9, **env_kwargs)  # fmt: skip
            if amap is not None:
                env = action_maps.MappedAction(env, amap)
            env = Monitor(env)
            env.reset(seed=seed + rank)
            env.action_space.seed(seed + rank)
            return env

        return make

    venv = DummyVecEnv([factory(i) for i in range(n_envs)])
    venv.seed(seed)
    return venv, pt


# --- the evaluation callback -----------------------------------------------------------
class DPGapCallback(BaseCallback):
    """Every ``eval_freq`` steps, run the deterministic policy on the evaluation mission
    and log its SOC-corrected cost and its gap to the DP optimum (``eval/gap_to_dp_pct``);
    keep the best model in ``best_dir``."""

    def __init__(self, pt, mission: str, dp_cost: float, eval_freq: int, best_dir: Path | None,
                 amap: action_maps.ActionMap | None = None, verbose: int = 0):  # fmt: skip
        super().__init__(verbose)
        from agents.policies.rollout import make_env
        from exms_gym.soc_correction import SocCorrection

        self.pt, self.mission, self.dp_cost = pt, mission, float(dp_cost)
        self.eval_freq = int(eval_freq)
        self.best_dir = best_dir
        self.amap = amap
        self.env = make_env(pt, mission)
        self.corr = SocCorrection.from_powertrain(pt)
        self.best_gap = float("inf")
        self.history: list[dict[str, float]] = []
        self._last = 0

    def _on_step(self) -> bool:
        if self.num_timesteps - self._last >= self.eval_freq:
            self._last = self.num_timesteps
            self.evaluate()
        return True

    def evaluate(self) -> dict[str, float]:
        from agents.policies.rl import RLPolicy
        from agents.policies.rollout import simulate

        venv = self.model.get_env()
        norm: Any = venv if hasattr(venv, "obs_rms") else None  # a VecNormalize
        pol = RLPolicy.from_model(self.model, norm, objective=self.pt.objective,
                                  amap=self.amap, pt=self.pt)  # fmt: skip
        tr = simulate(pol, self.env)
        j = float(self.corr.corrected(tr.objective_value, tr.soc_final, tr.soc[0]))
        gap = 100.0 * (j - self.dp_cost) / self.dp_cost
        row = {"timesteps": float(self.num_timesteps), "cost_soc_corrected": j,
               "soc_final": tr.soc_final, "gap_to_dp_pct": gap}  # fmt: skip
        self.history.append(row)
        self.logger.record("eval/gap_to_dp_pct", gap)
        self.logger.record("eval/soc_final", tr.soc_final)
        self.logger.record("eval/cost_soc_corrected", j)
        if gap < self.best_gap:
            self.best_gap = gap
            if self.best_dir is not None:
                self.best_dir.mkdir(parents=True, exist_ok=True)
                self.model.save(self.best_dir / "model.zip")
                if norm is not None:
                    norm.save(str(self.best_dir / "vecnormalize.pkl"))
        return row


# --- training --------------------------------------------------------------------------
def train(
    algo: str,
    objective: str,
    out: str | Path,
    *,
    missions: list[str] | None = None,
    timesteps: int | None = None,
    seed: int = 0,
    hyperparams: str | Path | None = None,
    resume: bool = False,
    eval_mission: str | None = None,
    eval_freq: int | None = None,
    dp_grid: str = "reference",
    checkpoint_freq: int | None = None,
    progress_bar: bool = True,
    tensorboard: bool = True,
    command: str | None = None,
    overwrite: bool = False,
    vehicle: Any = None,
) -> dict[str, Any]:
    """Train ``algo`` on ``objective`` and save it in ``out``; returns the ``meta.json``.

    Args:
        missions: training missions, drawn per episode (default ``["munson-slope"]``).
        timesteps: total environment steps (default: the config's ``n_timesteps``).
        eval_mission: the mission of the DP-gap callback (default: the first mission);
            ``eval_freq`` in steps (default: two episodes' worth across all envs, 0 = off).
        resume: continue from ``out/model.zip`` (and its normalization, replay buffer).
        overwrite: empty a non-empty ``out`` first (without it, and without ``resume``,
            a non-empty ``out`` is refused).
        vehicle: a profile name, a vehicle file or a ``Vehicle`` (default ``m_atv``);
            ``meta.json`` records its name and digest.

    Raises:
        InputError: a bad argument, named; every one is checked before training.
    """
    import torch
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback
    from stable_baselines3.common.utils import set_random_seed
    from stable_baselines3.common.vec_env import VecNormalize

    algo = algo.lower()
    missions = list(missions or ["munson-slope"])
    hp, v = _check_inputs(algo, objective, out, missions, timesteps, hyperparams, resume,
                          eval_mission, eval_freq, dp_grid, overwrite, vehicle)  # fmt: skip
    cls = load_algo(algo)
    total = int(timesteps if timesteps is not None else hp["n_timesteps"])
    out = Path(out)
    if overwrite:
        prepare_out_dir(out, overwrite=True)
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(1)
    set_random_seed(seed)

    n_envs, norm = hp["n_envs"], hp["normalize"]
    env_kwargs = dict(hp.get("env_kwargs") or {})
    amap = action_maps.from_hyperparams(hp, objective)
    from exms_gym.powertrain import Powertrain

    pt = Powertrain(v.cfg, objective=objective, costs=env_kwargs.get("costs", "poly"))
    venv, pt = make_train_env(objective, missions, n_envs, seed, env_kwargs, pt, amap)
    own = (
        "n_timesteps",
        "policy",
        "n_envs",
        "normalize",
        "env_kwargs",
        "action_map",
    )
    kwargs = {k: v for k, v in hp.items() if k not in own}
    model_file = out / "model.zip"
    if resume:
        if norm:
            venv = VecNormalize.load(str(out / "vecnormalize.pkl"), venv)
            venv.training = True
        model = cls.load(model_file, env=venv, device="cpu")
        buf = out / "replay_buffer.pkl"
        if hasattr(model, "load_replay_buffer") and buf.is_file():
            model.load_replay_buffer(buf)
    else:
        if norm:
            venv = VecNormalize(venv, gamma=kwargs.get("gamma", 0.99), **norm)
        model = cls(hp["policy"], venv, seed=seed, device="cpu", verbose=0,
                    tensorboard_log=str(out / "tb") if tensorboard else None, **kwargs)  # fmt: skip

    if not tensorboard:  # SB3 would make an empty log folder in the temporary folder per run
        from stable_baselines3.common.logger import Logger

        model.set_logger(Logger(folder=None, output_formats=[]))
    callbacks: list[BaseCallback] = []
    ckpt = checkpoint_freq if checkpoint_freq is not None else max(total // 4, 1)
    if ckpt > 0:
        callbacks.append(CheckpointCallback(
            save_freq=max(ckpt // n_envs, 1), save_path=str(out / "checkpoints"),
            name_prefix=algo, save_replay_buffer=algo == "sac", save_vecnormalize=bool(norm),
        ))  # fmt: skip
    eval_mission = eval_mission or missions[0]
    gap_cb = None
    dp_cost = None
    freq = eval_freq if eval_freq is not None else 2 * 1800 * n_envs
    if freq > 0:
        from agents.evaluate import dp_reference

        if progress_bar:  # a whole mission on the reference grid is a minute or two of DP
            print(f"the gap to the DP: the DP of {eval_mission} on the {dp_grid} grid "
                  "(solved once, then cached)", flush=True)  # fmt: skip
        dp = dp_reference(pt, eval_mission, grid=dp_grid)
        dp_cost = dp.soc_corrected
        gap_cb = DPGapCallback(pt, eval_mission, dp_cost, freq, out / "best", amap)
        callbacks.append(gap_cb)

    if progress_bar:
        callbacks.append(_Progress(planned_steps(model, total)))
    t0 = time.perf_counter()
    steps0 = model.num_timesteps
    model.learn(total_timesteps=total, callback=CallbackList(callbacks),
                reset_num_timesteps=not resume, tb_log_name=f"{algo}-{objective}")  # fmt: skip
    train_s = time.perf_counter() - t0
    steps = model.num_timesteps - steps0
    model.save(model_file)
    if norm:
        model.get_env().save(str(out / "vecnormalize.pkl"))
    if algo == "sac":
        model.save_replay_buffer(out / "replay_buffer.pkl")
    final = gap_cb.evaluate() if gap_cb is not None else None

    meta = {
        "name": algo,
        "algo": algo,
        "objective": objective,
        "missions": missions,
        **v.record(),
        "seed": seed,
        "action_map": amap.record() if amap is not None else None,
        "timesteps": int(model.num_timesteps),
        "hyperparams": _jsonable(hp),
        "command": command or " ".join(shlex.quote(a) for a in sys.argv),
        "train_time_s": train_s,
        "steps_per_s": steps / train_s if train_s > 0 else float("nan"),
        "torch_threads": 1,
        "eval_mission": eval_mission,
        "dp_grid": dp_grid,
        "dp_cost_soc_corrected": dp_cost,
        "final_eval": final,
        "best_gap_to_dp_pct": gap_cb.best_gap if gap_cb is not None else None,
        "eval_history": gap_cb.history if gap_cb is not None else [],
    }
    (out / "meta.json").write_text(json.dumps(meta, indent=2))
    return meta


def _check_inputs(algo, objective, out, missions, timesteps, hyperparams, resume,
                  eval_mission, eval_freq, dp_grid, overwrite,
                  vehicle=None) -> tuple[dict[str, Any], Any]:  # fmt: skip
    """Every argument of :func:`train` checked, before any work; the hyperparameters and
    the vehicle."""
    try:
        return _checked_inputs(algo, objective, out, missions, timesteps, hyperparams, resume,
                               eval_mission, eval_freq, dp_grid, overwrite, vehicle)  # fmt: skip
    except InputError as err:
        raise TrainInputError(err.argument, err.what) from None


def _checked_inputs(algo, objective, out, missions, timesteps, hyperparams, resume,
                    eval_mission, eval_freq, dp_grid, overwrite,
                    vehicle) -> tuple[dict[str, Any], Any]:  # fmt: skip
    from agents.inputs import check_out_dir, checked, checked_vehicle
    from agents.policies.rl import ALGOS
    from dp_benchmark.grid import load_grid
    from exms_gym.env_missions import check_bounds, load_demand
    from exms_gym.objectives import check_objective

    if algo not in ALGOS:
        raise InputError("algo", f"unknown algorithm {algo!r}; expected one of {', '.join(ALGOS)}")
    with checked("objective"):
        check_objective(objective)
    with checked("hyperparams"):
        hp = load_hyperparams(algo, hyperparams)
    try:
        action_maps.from_hyperparams(hp, objective)
    except PolicyError as err:
        raise InputError("hyperparams", f"{hyperparams or algo + '.yaml'}: {err}") from None
    if timesteps is not None and (isinstance(timesteps, bool) or timesteps <= 0):
        raise InputError("timesteps", f"timesteps must be a whole number > 0, got {timesteps!r}")
    if eval_freq is not None and (isinstance(eval_freq, bool) or eval_freq < 0):
        raise InputError("eval_freq", f"eval_freq must be >= 0 (0: off), got {eval_freq!r}")
    v = checked_vehicle(vehicle)
    for m in [*missions, *([eval_mission] if eval_mission else [])]:
        with checked("missions"):
            check_bounds(*load_demand(m, v.cfg, None))
    with checked("dp_grid"):
        load_grid(dp_grid)
    if resume and overwrite:
        raise InputError("resume", "resume and overwrite exclude each other")
    out = check_out_dir(out, overwrite=resume or overwrite)
    if resume and not (out / "model.zip").is_file():
        raise InputError("resume", f"no model at {out / 'model.zip'} to resume from")
    return hp, v


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, type):
        return f"{x.__module__}.{x.__name__}"
    return x
