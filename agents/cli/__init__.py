"""The ``exms`` command line: one subcommand per task, heavy imports inside each command."""

from __future__ import annotations

import inspect

import typer

from agents.cli import (
    convergence_cmd,
    dp_cmd,
    evaluate_cmd,
    maps_cmd,
    missions_cmd,
    pareto_cmd,
    sensitivity_cmd,
    sweep_cmd,
    train_cmd,
    tune_cmd,
)
from agents.cli.common import plain_warnings, refusing

app = typer.Typer(
    name="exms",
    help="Exergy management of a series hybrid electric truck: maps, missions, DP, policies.",
    no_args_is_help=True,
    add_completion=False,
)


def _version(shown: bool) -> None:
    if not shown:
        return
    from dp_benchmark.source import source_digest
    from exms_gym import __version__
    from exms_gym.maps import model_version

    typer.echo(f"exms {__version__} (model {model_version()}, DP solver {source_digest()})")
    raise typer.Exit()


@app.callback()
def _options(
    version: bool = typer.Option(
        False,
        "--version",
        callback=_version,
        is_eager=True,
        help="Show the version and the digests of the code of the model and of the DP "
        "solver, and exit.",
    ),
) -> None:
    """Exergy management of a series hybrid electric truck: maps, missions, DP, policies."""


app.add_typer(missions_cmd.app, name="missions")
app.add_typer(dp_cmd.app, name="dp")
dp_cmd.app.command("convergence")(convergence_cmd.convergence)
app.command("maps")(maps_cmd.maps)
app.command("train")(train_cmd.train)
app.command("evaluate")(evaluate_cmd.evaluate)
app.command("pareto")(pareto_cmd.pareto)
app.command("sweep")(sweep_cmd.sweep)
app.command("tune-aecms")(tune_cmd.tune_aecms)
app.command("sensitivity")(sensitivity_cmd.sensitivity)


@app.command("reproduce")
def reproduce(
    out: str = typer.Option("reports/paper", "--out", help="Output folder."),
    grid: str = typer.Option("quick", "--grid", help="DP grid: quick | paper | a YAML file."),
    retrain: bool = typer.Option(False, "--retrain", help="Train the RL policies anew."),
    horizon_s: int = typer.Option(None, "--horizon-s", help="Cut the missions to N seconds."),
    overwrite: bool = typer.Option(
        False, "--overwrite", help="Start over: empty --out first (else a rerun resumes)."
    ),
    profiles: str | None = typer.Option(
        None,
        "--profiles",
        help="Vehicle profiles, comma-separated: each gets the maps, the DP and the findings, "
        "the first also the fronts and the evaluation (default: m_atv,m_atv-paper,m_atv-seiliger).",
    ),
    workers: int | None = typer.Option(
        None,
        "--workers",
        help="The evaluation's runs at once, as Ray tasks (default: every core where Ray is "
        "installed; 1: one after another).",
    ),
) -> None:
    """Reproduce the paper: maps, missions, the three strategies by DP, online policies, report.

    Writes index.html and findings.json (the paper's findings against ours) into --out.
    A rerun into the same folder resumes: the parts that are up to date are skipped."""
    from agents.reproduce import PROFILES
    from agents.reproduce import reproduce as run
    from dp_benchmark.checkpoint import SolveInterrupted

    chosen = (
        PROFILES if profiles is None else tuple(p.strip() for p in profiles.split(",") if p.strip())
    )

    try:
        with refusing():  # an unknown grid, a bad horizon or folder, an invalid configuration
            run(
                out,
                grid=grid,
                retrain=retrain,
                horizon_s=horizon_s,
                overwrite=overwrite,
                profiles=chosen,
                workers=workers,
            )
    except SolveInterrupted as err:  # the parts done are kept, the DP solve checkpointed
        typer.echo(f"{err}; run the same command again to resume", err=True)
        raise typer.Exit(code=130) from None


def _reflow(t: typer.Typer) -> None:
    """Give each command its docstring with every paragraph on one line: Typer keeps the
    line breaks inside a paragraph, which a terminal of another width shows as ragged
    lines ("... resumes" / "(an interrupted ...")."""
    for info in t.registered_commands:
        if info.help is None and info.callback is not None:
            text = inspect.getdoc(info.callback) or ""
            info.help = "\n\n".join(" ".join(p.split()) for p in text.split("\n\n"))
    for group in t.registered_groups:
        if group.typer_instance is not None:
            _reflow(group.typer_instance)


_reflow(app)


def main() -> None:
    plain_warnings()
    app()
