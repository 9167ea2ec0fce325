"""``exms sensitivity --out DIR``: the one-at-a-time sensitivity of the paper's findings.

The study is :func:`agents.sensitivity.sensitivity`; an invalid study, a missing Ray or a
bad folder exits with code 2 and its message.
"""

from __future__ import annotations

import typer

from agents.cli.common import VEHICLE_HELP, refusing


def sensitivity(
    out: str = typer.Option("reports/sensitivity", "--out", help="The study's folder."),
    study: str = typer.Option(
        None,
        "--study",
        help="Study YAML file (default: the shipped configs/sweeps/sensitivity.yaml).",
    ),
    vehicle: str = typer.Option(None, "--vehicle", help="The base of the study: " + VEHICLE_HELP),
    in_process: bool = typer.Option(
        False, "--in-process", help="Run one after another in this process, without Ray."
    ),
    num_cpus: int = typer.Option(None, "--num-cpus", help="Cores of the local Ray."),
    overwrite: bool = typer.Option(
        False, "--overwrite", help="Start over: empty --out first (else a rerun resumes)."
    ),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="Progress bars."),
) -> None:
    """Move each uncertain parameter alone over its range and see which finding it moves.

    Every mission and strategy is solved by DP for each value; the study writes which
    parameter moves which finding, and where its verdict flips."""
    from agents.sensitivity import sensitivity as run
    from agents.sweep import import_ray

    with refusing():  # an invalid study, Ray missing, a bad folder
        if not in_process:
            import_ray()
        run(out, study, vehicle=vehicle, in_process=in_process, num_cpus=num_cpus, progress=progress,
            overwrite=overwrite)  # fmt: skip
