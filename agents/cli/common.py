"""What every command does with a bad input: one line on stderr, exit code 2.

``error: <what is wrong> (<where>)``: the where is the option the value came from (an
:class:`agents.inputs.InputError` names its argument, shown here as the option), and
the message itself names the key, the row and column where it can. Only user errors
(``ValueError`` and its kinds, a policy that cannot be built) are caught; an internal
bug keeps its traceback.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path

import typer

__all__ = ["VEHICLE_HELP", "fail", "option_name", "plain_warnings", "refusing"]

#: the ``--vehicle`` option's help: the shipped profiles, the default first, or a file
VEHICLE_HELP = "m_atv (default) | m_atv-paper | m_atv-seiliger | FILE."


def option_name(argument: str, options: Mapping[str, str] | None = None) -> str:
    """The command-line option of a library argument (``aux_kw`` -> ``--aux-kw``)."""
    if options and argument in options:
        return options[argument]
    if argument.startswith("-") or argument.isupper():  # an option, or an argument's name
        return argument
    return "--" + argument.replace("_", "-")


def fail(err: Exception | str, options: Mapping[str, str] | None = None) -> typer.Exit:
    """Print ``err`` as one ``error:`` line on stderr; return the exit (code 2) to raise."""
    from agents.inputs import InputError

    if isinstance(err, InputError):
        text = f"{err.what} ({option_name(err.argument, options)})"
    else:
        text = str(err)
    typer.echo("error: " + " ".join(text.split()), err=True)
    return typer.Exit(2)


@contextmanager
def refusing(options: Mapping[str, str] | None = None) -> Iterator[None]:
    """Run a command's work; a user error ends it with :func:`fail`."""
    from agents.policies.interface import PolicyError

    try:
        yield
    except (ValueError, PolicyError) as err:
        raise fail(err, options) from None


def _packages() -> tuple[str, ...]:
    import agents
    import dp_benchmark
    import exms_gym

    return tuple(
        str(Path(str(m.__file__)).parent) + os.sep for m in (agents, dp_benchmark, exms_gym)
    )


def plain_warnings() -> None:
    """Show the project's own warnings as one ``warning:`` line on stderr.

    Python's default shows the source file and line that warned, which tells a user of
    the command nothing (a resampled cycle file, a dashboard without a display). Warnings
    from other code (a library's deprecation, a user's policy file) keep that format."""
    ours, default = _packages(), warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):  # noqa: ANN001
        if issubclass(category, UserWarning) and str(filename).startswith(ours):
            typer.echo("warning: " + " ".join(str(message).split()), err=True)
        else:
            default(message, category, filename, lineno, file, line)

    warnings.showwarning = show
