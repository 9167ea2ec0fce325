"""``exms train``: train PPO or SAC on ExergyHEV-v0 (stable-baselines3)."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path
from typing import Annotated

import typer

from agents.cli.common import VEHICLE_HELP, refusing


def train(
    out: Annotated[Path, typer.Option("--out", help="Output folder (model, logs, meta.json).")],
    algo: Annotated[str, typer.Option("--algo", help="ppo | sac.")] = "ppo",
    objective: Annotated[
        str,
        typer.Option(
            "--objective",
            help="fuel | exergy_destruction | heat_exergy | weights (fuel=1,heat_exergy=0.5).",
        ),
    ] = "fuel",
    missions: Annotated[
        str, typer.Option("--missions", help="Comma-separated training missions.")
    ] = "munson-slope",
    timesteps: Annotated[
        int | None, typer.Option("--timesteps", help="Total steps (default: the config's).")
    ] = None,
    seed: Annotated[int, typer.Option("--seed", help="Random seed.")] = 0,
    config: Annotated[
        Path | None, typer.Option("--config", help="Hyperparameter YAML (rl-zoo3 format).")
    ] = None,
    resume: Annotated[bool, typer.Option("--resume", help="Continue from OUT/model.zip.")] = False,
    eval_freq: Annotated[
        int | None, typer.Option("--eval-freq", help="Steps between DP-gap evaluations (0: off).")
    ] = None,
    grid: Annotated[
        str, typer.Option("--grid", help="DP grid of the gap reference.")
    ] = "reference",
    progress: Annotated[bool, typer.Option("--progress/--no-progress")] = True,
    overwrite: Annotated[
        bool, typer.Option("--overwrite", help="Empty a non-empty --out folder first.")
    ] = False,
    vehicle: Annotated[str | None, typer.Option("--vehicle", help=VEHICLE_HELP)] = None,
) -> None:
    """Train a policy; the evaluation callback logs its SOC-corrected gap to the DP.

    A non-empty --out is refused unless --resume (continue its model) or --overwrite."""
    from agents.train import train as run

    with refusing({"hyperparams": "--config", "dp_grid": "--grid"}):
        meta = run(
            algo, objective, out,
            missions=[m.strip() for m in missions.split(",") if m.strip()],
            timesteps=timesteps, seed=seed, hyperparams=config, resume=resume,
            eval_freq=eval_freq, dp_grid=grid, progress_bar=progress,
            command="exms " + " ".join(shlex.quote(a) for a in sys.argv[1:]),
            overwrite=overwrite, vehicle=vehicle,
        )  # fmt: skip
    gap = meta.get("best_gap_to_dp_pct")
    typer.echo(
        f"{meta['algo']} {meta['objective']}: {meta['timesteps']} steps in "
        f"{meta['train_time_s']:.0f} s ({meta['steps_per_s']:.0f} steps/s); best gap to DP "
        + (f"{gap:+.2f} %" if gap is not None else "not evaluated")
        + f"; saved in {out}"
    )
