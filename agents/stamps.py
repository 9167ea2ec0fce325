"""Stamps of long runs' parts: a part done with the same inputs is skipped on a rerun.

A part writes its outputs into its own folder, then a ``stamp.json`` holding the digest of
everything it depended on (the vehicle config, the model and DP sources, the package
version, and the part's own arguments). A rerun whose stamp matches, and whose outputs
read back, skips the part; a damaged stamp or output is one warning line and the part
runs again.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from exms_gym import __version__
from exms_gym.cache import atomic_write, load_or_none
from exms_gym.digest import digest

__all__ = ["done", "mark", "resume_folder", "stamp"]


def stamp(cfg_digest: str | None = None, **parts: object) -> str:
    """The digest of a part's inputs: ``cfg_digest`` (default: the default vehicle's), the
    model and DP sources, the package version and ``parts``."""
    from dp_benchmark.source import source_digest
    from exms_gym.config import load_vehicle_config
    from exms_gym.maps import model_version

    cfg = cfg_digest if cfg_digest is not None else load_vehicle_config().digest()
    return digest({"cfg": cfg, "model": model_version(), "dp": source_digest(),
                   "version": __version__, **parts})  # fmt: skip


def _read_record(file: Path) -> dict:
    data = json.loads(file.read_text())
    if not isinstance(data, dict) or "stamp" not in data:
        raise ValueError("no stamp in it")
    return data


def _read_stamp(file: Path) -> str:
    return str(_read_record(file)["stamp"])


def _what_differs(stored: dict, inputs: dict[str, object]) -> str:
    """What a folder's record holds other than ``inputs``: the keys whose values differ,
    or, where none does, the content of the files and code they name."""
    now = json.loads(json.dumps(inputs))  # as the record would hold them
    keys = [k for k in now if stored.get(k) != now[k]]
    if keys:
        return "other " + ", ".join(keys)
    return ("the same inputs by name whose files (a policy, a model, a mission, a grid) or "
            "model or solver code have changed since")  # fmt: skip


def _read_output(file: Path) -> object:
    return json.loads(file.read_text()) if file.suffix == ".json" else pd.read_csv(file)


def done(folder: Path, value: str, *outputs: str) -> bool:
    """Whether the part in ``folder`` is stamped ``value`` and its ``outputs`` (JSON or CSV
    files) read back."""
    if load_or_none(folder / "stamp.json", _read_stamp, "stamp") != value:
        return False
    return all(
        load_or_none(folder / name, _read_output, "part output") is not None for name in outputs
    )


def mark(folder: Path, value: str) -> None:
    """Stamp the part in ``folder`` as done with inputs ``value`` (atomically)."""
    atomic_write(folder / "stamp.json", lambda f: f.write_text(json.dumps({"stamp": value})))


def resume_folder(out: str | Path, record: str, value: str, inputs: dict[str, object], *,
                  resume: bool, overwrite: bool, what: str) -> Path:  # fmt: skip
    """Make ``out`` the folder of a run whose inputs are stamped ``value``, and write
    ``out/record`` (the stamp and ``inputs``).

    With ``resume``, a folder whose ``record`` holds the same stamp is kept as it is, to be
    resumed; any other non-empty folder is emptied first with ``overwrite``, else refused
    as holding no ``what`` of these inputs.

    Raises:
        InputError: naming ``out``.
    """
    from agents.inputs import resume_dir

    file = Path(out) / record
    stored = load_or_none(file, _read_record, f"{what} record") if resume else None
    ours = stored is not None and stored.get("stamp") == value
    holds = "is not empty"
    if resume:
        holds += f" and holds no {what} of these inputs to resume"
        if stored is not None:
            holds += f", but one of {_what_differs(stored, inputs)}"
    folder = resume_dir(out, ours=ours, overwrite=overwrite and not ours, holds=holds)
    text = json.dumps({"stamp": value, **inputs}, indent=2)
    atomic_write(file, lambda f: f.write_text(text))
    return folder
