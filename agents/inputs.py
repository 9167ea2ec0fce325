"""User inputs of the runs: the error that names the argument, and the output folders.

Every run checks its inputs before any work. A bad value raises :class:`InputError`, whose
``argument`` is the name of the argument it came from (the command line shows it as the
option: ``aux_kw`` is ``--aux-kw``). Output folders are checked the same way: not a
file, writable, and empty unless the run may overwrite them (then they are emptied
first), so that a folder never mixes the results of two runs.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

__all__ = [
    "InputError",
    "check_out_dir",
    "check_out_file",
    "check_workers",
    "checked",
    "checked_vehicle",
    "empty_dir",
    "prepare_out_dir",
]


class InputError(ValueError):
    """A value of one argument that cannot be used.

    Attributes:
        argument: the argument's name (``grid``, ``aux_kw``, ``out``).
        what: what is wrong with it, naming the key, the row and column where it can.
    """

    def __init__(self, argument: str, what: str):
        super().__init__(f"{what} ({argument})")
        self.argument, self.what = argument, what


@contextmanager
def checked(argument: str) -> Iterator[None]:
    """Turn a ``ValueError`` raised inside into an :class:`InputError` of ``argument``
    (one already naming its argument passes unchanged)."""
    try:
        yield
    except InputError:
        raise
    except ValueError as err:
        raise InputError(argument, " ".join(str(err).split())) from None


def checked_vehicle(vehicle: Any = None, argument: str = "vehicle") -> Any:
    """The :class:`~exms_gym.profiles.Vehicle` that ``vehicle`` names (a profile name, a
    vehicle file, a ``Vehicle``, or ``None``: the default profile).

    Raises:
        InputError: naming ``argument`` (an unknown profile, a bad file or key).
    """
    from exms_gym.profiles import load_vehicle

    with checked(argument):
        return load_vehicle(vehicle)


def check_workers(workers: Any, argument: str = "workers") -> None:
    """Refuse a number of runs at once that is not a whole number >= 1 (``None``, the
    caller's default, passes).

    Raises:
        InputError: naming ``argument``.
    """
    if workers is None:
        return
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InputError(argument, f"the number of workers must be a whole number >= 1, "
                         f"got {workers!r}")  # fmt: skip


def _existing_ancestor(path: Path) -> Path:
    here = path.absolute()
    while not here.exists() and here != here.parent:
        here = here.parent
    return here


def _check_creatable(path: Path, argument: str) -> None:
    """``path`` (a folder) exists or can be created, and can be written."""
    if path.exists() and not path.is_dir():
        raise InputError(argument, f"{path} is a file, not a folder")
    base = _existing_ancestor(path)
    if not base.is_dir():
        raise InputError(argument, f"cannot create the folder {path}: {base} is a file")
    if not os.access(base, os.W_OK | os.X_OK):
        raise InputError(argument, f"cannot write into {base}: permission denied")


def check_out_dir(path: str | Path, *, overwrite: bool = False, argument: str = "out") -> Path:
    """Check, without touching anything, that ``path`` can be a results folder: not a
    file, creatable and writable, and empty unless ``overwrite``.

    Raises:
        InputError: naming ``argument``.
    """
    path = Path(path)
    _check_creatable(path, argument)
    content = sorted(p.name for p in path.iterdir()) if path.is_dir() else []
    if content and not overwrite:
        shown = ", ".join(content[:3]) + (", ..." if len(content) > 3 else "")
        raise InputError(
            argument,
            f"the folder {path} is not empty (it holds {shown}): choose another folder, "
            "or give --overwrite to empty it first",
        )
    return path


def prepare_out_dir(path: str | Path, *, overwrite: bool = False, argument: str = "out") -> Path:
    """Make ``path`` an empty results folder (see :func:`check_out_dir`); with
    ``overwrite`` its content is removed first (see :func:`empty_dir`)."""
    path = check_out_dir(path, overwrite=overwrite, argument=argument)
    path.mkdir(parents=True, exist_ok=True)
    if any(path.iterdir()):
        empty_dir(path, argument)
    return path


def empty_dir(path: str | Path, argument: str = "out") -> None:
    """Remove everything inside ``path``; refused for a folder that holds the working
    directory or the home folder."""
    here = Path(path).resolve()
    for guarded in (Path.cwd().resolve(), Path.home().resolve()):
        if guarded == here or here in guarded.parents:
            raise InputError(argument, f"refusing to empty {path}: it holds {guarded}")
    for child in here.iterdir():
        if child.is_dir() and not child.is_symlink():
            shutil.rmtree(child)
        else:
            child.unlink()


def resume_dir(path: str | Path, *, ours: bool, overwrite: bool, holds: str,
               argument: str = "out") -> Path:  # fmt: skip
    """Make ``path`` a folder a command resumes into: kept when it is empty or ``ours``
    (holds this command's earlier run), emptied first with ``overwrite``, else refused
    as one that ``holds`` something else.

    Raises:
        InputError: naming ``argument``.
    """
    path = Path(path)
    if path.is_dir() and any(path.iterdir()):
        if overwrite:
            empty_dir(path, argument)
        elif not ours:
            raise InputError(argument, f"the folder {path} {holds}: choose another folder, "
                             "or give --overwrite to empty it first")  # fmt: skip
    path.mkdir(parents=True, exist_ok=True)
    return path


def check_out_file(path: str | Path, suffixes: tuple[str, ...], *, argument: str = "out") -> Path:
    """Check, without touching anything, that a file with one of ``suffixes`` can be
    written at ``path`` (its folder is created when it is written)."""
    path = Path(path)
    if path.is_dir():
        raise InputError(argument, f"{path} is a folder; give a file name ending in "
                                   f"{' or '.join(suffixes)}")  # fmt: skip
    if path.suffix.lower() not in suffixes:
        raise InputError(argument, f"unknown file type {path.suffix!r} of {path}; use "
                                   f"{' or '.join(suffixes)}")  # fmt: skip
    _check_creatable(path.parent, argument)
    return path
