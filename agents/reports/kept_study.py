"""The kept sensitivity study of a vehicle profile, as a section of the ``exms reproduce``
report.

The study (``exms sensitivity``, :mod:`agents.sensitivity`) takes far longer than the
report, so the tables of the studies around the shipped profiles are shipped with the
package, ``agents/data/sensitivity/<profile>/`` (:data:`KEPT_STUDIES`; docs/modelling.md
§12.2 says how they are refreshed). :func:`kept_study_section` shows a kept study as
:func:`agents.reports.sensitivity.sensitivity_section` does, after copying its tables into
the report's folder and drawing its tornado charts there from its ``findings.csv``, so
that the report holds everything it shows — provided the study was measured on the
vehicle configuration the report runs (its digest) and, where the study records it, on
the same model code (:func:`exms_gym.maps.model_version`). A study of another
configuration or model is not shown as if it were current: the section says which it was
measured on and gives the command that refreshes it.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from agents.reports import html
from agents.reports.sensitivity import sensitivity_section, tornado_figure, tornado_table
from exms_gym.config import shipped_path
from exms_gym.digest import files_digest

__all__ = ["KEPT_FILES", "KEPT_STUDIES", "KeptStudy", "kept_study_section", "other_model",
           "read_findings_csv"]  # fmt: skip

#: where the kept studies are, one folder per profile
KEPT_STUDIES = shipped_path("agents", "data", "sensitivity")
#: the files of a kept study (the CSV and JSON outputs of ``exms sensitivity``, less
#: ``tornado.csv``, which its ``findings.csv`` gives); ``variants.csv`` may be missing
KEPT_FILES = ("sensitivity.json", "findings.csv", "flips.csv", "flip_summary.csv",
              "explanations.json", "variants.csv")  # fmt: skip
#: the columns of ``findings.csv`` that hold a number, a word or nothing
_VALUES = ("value", "base_value", "target", "metric_value")


@dataclass(frozen=True)
class KeptStudy:
    """The kept study of one profile, and what the report that shows it runs.

    Attributes:
        profile: the profile's name (the study's ``--vehicle``).
        folder: the kept study (``KEPT_STUDIES / profile`` for a shipped profile).
        config_digest: the digest of the profile's configuration the report runs.
        model_version: the model code's version the report runs.
    """

    profile: str
    folder: Path
    config_digest: str
    model_version: str


def _value(text: str) -> float | str | None:
    if text == "":
        return None
    try:
        return float(text)
    except ValueError:
        return text


def read_findings_csv(path: str | Path) -> pd.DataFrame:
    """A study's ``findings.csv`` read back as :func:`agents.sensitivity.findings_frame`
    gave it: the base's ``parameter`` ``""``, a value a number, a word or ``None`` (not
    measured), ``measured`` and ``verdict`` booleans."""
    df = pd.read_csv(path, dtype=str, keep_default_na=False)
    for col in ("measured", "verdict"):
        bad = sorted(set(df[col]) - {"True", "False"})
        if bad:
            raise ValueError(f"{path}: column {col} holds {bad}, not True/False")
        df[col] = df[col] == "True"
    for col in _VALUES:
        df[col] = pd.Series([_value(v) for v in df[col]], index=df.index, dtype=object)
    return df


def _command(profile: str) -> str:
    return (f"exms sensitivity --out reports/sensitivity-{profile} --vehicle {profile}, then "
            f"copy its CSV and JSON files into agents/data/sensitivity/{profile}/")  # fmt: skip


def other_model(recorded: Mapping[str, Any], config_digest: str, model_version: str) -> list[str]:
    """What a kept result was measured on (``recorded``: its ``config_digest`` and, where
    it records one, ``model_version``) that a report running ``config_digest`` and
    ``model_version`` does not run; empty where it is of the report's own model."""
    why = []
    if recorded.get("config_digest") != config_digest:
        why.append(f"the vehicle configuration {recorded.get('config_digest')} (this report "
                   f"runs {config_digest})")  # fmt: skip
    if recorded.get("model_version") not in (None, model_version):
        why.append(f"the model code {recorded['model_version']} (this report runs "
                   f"{model_version})")  # fmt: skip
    return why


def _copy(study: KeptStudy, dest: Path, meta: dict[str, Any]) -> None:
    """The kept files into ``dest``, the tornado charts drawn there from its findings and
    ``sensitivity.json`` naming them; skipped when ``dest`` holds the same files' copy."""
    kept = [study.folder / n for n in KEPT_FILES if (study.folder / n).is_file()]
    key = files_digest(kept)
    done = dest / "sensitivity.json"
    if done.is_file():
        old = json.loads(done.read_text())
        if old.get("kept_files") == key and all((dest / f).is_file()
                                                for f in old.get("figures", {}).values()):  # fmt: skip
            return
    if dest.exists():
        shutil.rmtree(dest)
    dest.mkdir(parents=True)
    for path in kept:
        if path.name != "sensitivity.json":
            shutil.copyfile(path, dest / path.name)
    tornado = tornado_table(read_findings_csv(study.folder / "findings.csv"))
    tornado.to_csv(dest / "tornado.csv", index=False)
    figures = {}
    for finding in dict.fromkeys(tornado["finding"]):
        made = tornado_figure(tornado, finding, dest / f"tornado_{finding}.png")
        if made is not None:
            figures[finding] = made.name
    meta = {**meta, "figures": figures, "kept_files": key}
    done.write_text(json.dumps(meta, indent=1, default=str) + "\n")


def kept_study_section(study: KeptStudy, out: str | Path, *, grid: str | None = None) -> list[str]:
    """The section "Sensitivity of the findings" of ``study.profile`` for the page in
    ``out``: the kept study (:func:`agents.reports.sensitivity.sensitivity_section`), its
    tables and charts in ``out/sensitivity/<profile>/``; or, for a study of another
    configuration or model code, or none kept, a notice saying so and the command that
    refreshes it. ``grid``: the report's DP grid, named where the study's differs."""
    out = Path(out)
    title = f"Sensitivity of the findings: {study.profile}"
    head = f"<h2>{html.escape(title)}</h2>"
    meta_file = study.folder / "sensitivity.json"
    if not meta_file.is_file() or not (study.folder / "findings.csv").is_file():
        return [head, f"<p>No sensitivity study of {html.escape(study.profile)} is kept in the "
                f"repository. It is made by: <code>{html.escape(_command(study.profile))}"
                "</code>.</p>"]  # fmt: skip
    meta = json.loads(meta_file.read_text())
    other = other_model(meta, study.config_digest, study.model_version)
    dest = out / "sensitivity" / Path(study.profile).name
    if other:
        shutil.rmtree(dest, ignore_errors=True)  # an earlier run's copy: not this model's
        return [head, f"<p><b>The kept study is of another model</b>: it was measured on "
                f"{html.escape('; '.join(other))}, so its numbers are not this report's and "
                f"are not shown. Refresh it with: <code>{html.escape(_command(study.profile))}"
                "</code>.</p>"]  # fmt: skip
    _copy(study, dest, meta)
    parts = sensitivity_section(dest, out, title=title)
    notes = []
    if "model_version" not in meta:
        notes.append(f"The kept study records the vehicle configuration it was measured on "
                     f"({meta['config_digest']}, the one this report runs) but not the model "
                     "code's version: a change of the model code since it was kept is not "
                     f"detected here; {_command(study.profile)} refreshes it.")  # fmt: skip
    if grid is not None and meta.get("grid") not in (None, grid):
        notes.append(f"The study's DP ran on the {meta['grid']} grid, this report's on the "
                     f"{grid} grid.")  # fmt: skip
    return [*parts[:2], *(f"<p>{html.escape(n)}</p>" for n in notes), *parts[2:]]
