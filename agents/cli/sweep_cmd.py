"""``exms sweep SPEC.yaml --out DIR``: every combination of a spec's axes as one Ray task.

The sweep is :func:`agents.sweep.run_sweep`; an invalid spec, a missing Ray (the message
says how to install it) or a run no node can take exits with code 2 and its message.
"""

from __future__ import annotations

import typer


def sweep(
    spec: str = typer.Argument(..., help="Sweep spec YAML file (axes, kind, resources)."),
    out: str = typer.Option("reports/sweep", "--out", help="Folder of results.csv."),
    address: str = typer.Option(
        None,
        "--address",
        help="Ray cluster to join: auto | HOST:6379 | ray://HOST:10001 "
        "(default: a local Ray on this machine's cores).",
    ),  # fmt: skip
    num_cpus: int = typer.Option(None, "--num-cpus", help="Cores of the local Ray."),
    in_process: bool = typer.Option(
        False, "--in-process", help="Run one after another in this process, without Ray."
    ),
    retry_failed: bool = typer.Option(False, "--retry-failed", help="Run failed runs again."),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="Progress bar."),
) -> None:
    """Run a sweep; each finished run appends a row to DIR/results.csv, a rerun skips them."""
    from agents.sweep import SweepError, import_ray, run_sweep

    try:
        if not in_process:
            import_ray()
        df = run_sweep(spec, out, address, progress, num_cpus=num_cpus, in_process=in_process,
                       retry_failed=retry_failed)  # fmt: skip
    except SweepError as err:
        typer.echo(f"error: {err}", err=True)
        raise typer.Exit(code=2) from None
    counts = df["status"].value_counts().to_dict() if len(df) else {}
    summary = ", ".join(f"{n} {s}" for s, n in sorted(counts.items()))
    typer.echo(f"{len(df)} runs in {out}/results.csv ({summary or 'none'})")
