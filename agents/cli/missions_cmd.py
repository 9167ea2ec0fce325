"""``exms missions``: list and show driving missions."""

import typer

app = typer.Typer(help="Driving missions: list the shipped ones, show one.", no_args_is_help=True)
