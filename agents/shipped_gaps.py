"""The gaps to the DP that the shipped RL policies' ``meta.json`` claim, measured afresh.

Each shipped policy's ``meta.json`` names the mission (``eval_mission``), the objective
and the DP grid (``dp_grid``) its gap was measured on. :func:`measure` runs what
``exms evaluate --policies dp,ppo,sac --missions <mission> --objectives <objective>
--grid <grid>`` runs on exactly those (the DP reference from its cache when it is there)
and returns each policy's SOC-corrected gap; :func:`refresh` writes the gaps back into
the ``meta.json`` files with the evaluation that produced them:

    python -m agents.shipped_gaps          # re-measure every shipped policy, rewrite meta.json
    python -m agents.shipped_gaps --ship   # first ship what `exms train --out` left there

:func:`ship` turns a training folder into a shipped one: the model the evaluation
callback kept (``best/``) replaces the final one, and the rest of training (checkpoints,
TensorBoard logs, SAC's replay buffer) goes.

The training-time gaps of ``meta.json`` (``final_eval``, ``eval_history``,
``best_gap_to_dp_pct``) are the stored SOC-corrected costs of the callback's evaluations
over a DP cost; :func:`refresh` recomputes them over the fresh DP cost, once it has
checked that the shipped model's fresh cost reproduces its stored one (the environment
did not change). Where it does not (the model's physics changed since training), the
stored costs belong to the earlier model: :func:`refresh` leaves ``final_eval`` and
``eval_history`` as they are, sets ``best_gap_to_dp_pct`` to the shipped model's gap
measured now, and records ``trained_on_earlier_model`` with the vehicle configuration's
digest of the measurement, so that the meta says which model its numbers are of.
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path
from typing import Any

import pandas as pd

from agents.policies.rl import SHIPPED_DIR

__all__ = ["HELD_OUT_MISSIONS", "measure", "refresh", "ship", "shipped_folders"]

#: the missions no shipped policy is trained on (docs/modelling.md §10.7)
HELD_OUT_MISSIONS = ("munson", "munson-slope-aux40", "udds", "hwfet", "random-101",
                     "random-102", "random-103", "random-104", "random-105")  # fmt: skip
SHIPPED_NOTE = (
    "the model with the smallest SOC-corrected gap to the DP seen by the "
    "evaluation callback (every eval_freq steps on the evaluation mission)"
)

# the shipped model's fresh cost against its stored training-time one, relative
REPRODUCED_RTOL = 1e-9


def shipped_folders() -> list[Path]:
    """The folders of the shipped policies (``<algo>-<objective>``)."""
    return sorted(p.parent for p in SHIPPED_DIR.glob("*/meta.json"))


def _command(policies: list[str], mission: str, objective: str, grid: str) -> str:
    return (f"exms evaluate --policies dp,{','.join(policies)} --missions {mission} "
            f"--objectives {objective} --grid {grid}")  # fmt: skip


def measure(folders: list[Path] | None = None, out: str | Path | None = None) -> pd.DataFrame:
    """Evaluate each policy folder on what its ``meta.json`` claims; one row per folder:
    folder, objective, mission, grid, cost (SOC-corrected, SI), dp_cost, gap_pct, command.
    ``out`` keeps the evaluations' files (a temporary folder otherwise)."""
    from agents.evaluate import evaluate
    from exms_gym.objectives import report_unit

    folders = shipped_folders() if folders is None else [Path(f) for f in folders]
    groups: dict[tuple[str, str, str], list[Path]] = {}
    for folder in folders:
        meta = json.loads((folder / "meta.json").read_text())
        claim = (meta["eval_mission"], meta["objective"], meta.get("dp_grid", "quick"))
        groups.setdefault(claim, []).append(folder)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(out) if out is not None else Path(tmp)
        for i, ((mission, objective, grid), members) in enumerate(groups.items()):
            df = evaluate(["dp", *map(str, members)], [mission], [objective], base / str(i),
                          grid=grid, figures=False, progress=False)  # fmt: skip
            f = report_unit(objective)[1]
            dp_cost = float(df.loc[df.policy == "dp", "objective_value_soc_corrected"].iloc[0])
            algos = [json.loads((m / "meta.json").read_text())["algo"] for m in members]
            for folder in members:
                row = df[df.policy == folder.name].iloc[0]
                rows.append({
                    "folder": folder, "objective": objective, "mission": mission, "grid": grid,
                    "cost": float(row.objective_value_soc_corrected) / f, "dp_cost": dp_cost / f,
                    "gap_pct": float(row.gap_to_dp_pct),
                    "command": _command(sorted(set(algos)), mission, objective, grid),
                })  # fmt: skip
    return pd.DataFrame(rows)


def _gap(cost: float, dp_cost: float) -> float:
    return 100.0 * (cost - dp_cost) / dp_cost


def refresh(folders: list[Path] | None = None) -> pd.DataFrame:
    """Measure (:func:`measure`) and write the gaps into each folder's ``meta.json``."""
    from dp_benchmark.source import source_digest
    from exms_gym import __version__
    from exms_gym.config import load_vehicle_config

    config_digest = load_vehicle_config().digest()
    got = measure(folders)
    for r in got.itertuples():
        file = Path(r.folder) / "meta.json"
        meta: dict[str, Any] = json.loads(file.read_text())
        history = meta.get("eval_history") or []
        stored = min(history, key=lambda h: h["cost_soc_corrected"], default=None)
        reproduced = stored is not None and abs(r.cost - stored["cost_soc_corrected"]) <= (
            REPRODUCED_RTOL * abs(r.cost)
        )
        meta["measured_gap_to_dp_pct"] = r.gap_pct
        meta["dp_cost_soc_corrected"] = r.dp_cost
        meta["gap_reference"] = (
            f"DP on the {r.grid} grid, {r.mission}, SOC-corrected (see gap_evaluation)"
        )
        note = "measured_gap_to_dp_pct: the shipped model in this evaluation"
        if reproduced:
            for h in [*history, meta.get("final_eval") or {}]:
                if "cost_soc_corrected" in h:
                    h["gap_to_dp_pct"] = _gap(h["cost_soc_corrected"], r.dp_cost)
            meta["best_gap_to_dp_pct"] = min(h["gap_to_dp_pct"] for h in history)
            meta.pop("trained_on_earlier_model", None)
            note += ("; final_eval, eval_history and best_gap_to_dp_pct: the training-time "
                     "costs (the shipped model's reproduced exactly) over this DP cost")  # fmt: skip
        else:
            meta["best_gap_to_dp_pct"] = r.gap_pct
            meta["trained_on_earlier_model"] = (
                "trained on an earlier vehicle model: the shipped model's cost here is not "
                "its stored training-time one; retrain to evaluate the training on this model"
            )
            note += ("; best_gap_to_dp_pct: the shipped model's, measured here; final_eval "
                     "and eval_history: training-time costs on the earlier model, not "
                     "comparable with this DP cost")  # fmt: skip
        meta["gap_evaluation"] = {"command": r.command, "exms": __version__,
                                  "dp_solver_source": source_digest(),
                                  "vehicle_config": config_digest, "note": note}  # fmt: skip
        file.write_text(json.dumps(meta, indent=2) + "\n")
    return got


def ship(folder: str | Path) -> Path:
    """Make a training folder (``exms train --out``) a shipped policy, in place.

    Raises:
        FileNotFoundError: the folder has no ``best/model.zip`` (trained without the
            evaluation callback, or shipped already).
        ValueError: a held-out mission is among its training missions.
    """
    import shutil

    folder = Path(folder)
    best = folder / "best"
    if not (best / "model.zip").is_file():
        raise FileNotFoundError(f"{folder}: no best/model.zip to ship")
    file = folder / "meta.json"
    meta: dict[str, Any] = json.loads(file.read_text())
    trained_on = sorted(set(meta.get("missions", [])) & set(HELD_OUT_MISSIONS))
    if trained_on:
        raise ValueError(f"{folder}: trained on held-out missions {', '.join(trained_on)}")
    for name in ("model.zip", "vecnormalize.pkl"):
        (folder / name).unlink(missing_ok=True)
        if (best / name).is_file():
            shutil.move(best / name, folder / name)
    for name in ("best", "checkpoints", "tb"):
        shutil.rmtree(folder / name, ignore_errors=True)
    (folder / "replay_buffer.pkl").unlink(missing_ok=True)
    meta["shipped"] = SHIPPED_NOTE
    meta["held_out_missions"] = list(HELD_OUT_MISSIONS)
    file.write_text(json.dumps(meta, indent=2) + "\n")
    return folder


if __name__ == "__main__":
    import sys

    if "--ship" in sys.argv[1:]:
        for f in shipped_folders():
            if (f / "best").is_dir():
                print(f"shipped {ship(f)}")
    table = refresh()
    for r in table.itertuples():
        print(f"{Path(r.folder).name:>24}: gap {r.gap_pct:+.2f} % ({r.command})")
