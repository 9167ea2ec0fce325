"""``exms dp``: Dynamic Programming solves, comparisons and problem export."""

import typer

app = typer.Typer(help="Dynamic Programming benchmark.", no_args_is_help=True)
