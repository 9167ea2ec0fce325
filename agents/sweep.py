"""Sweeps: every combination of a spec's axes run as one Ray task, each result one row.

:func:`run_sweep` expands a spec (:mod:`agents.sweep_spec`) into runs, leaves out those
already in ``DIR/results.csv`` (by their content key, ``run_key``), runs the others as Ray
tasks (:func:`agents.sweep_tasks.execute_run`) and appends each finished run's row as soon
as it comes back: its inputs (the vehicle's profile name and configuration digest among
them, ``vehicle`` and ``vehicle_digest``), its metrics, its status and error, its wall time
and where it ran (an evaluate sweep's frame adds each policy's gap to the ``dp`` row of the
same inputs). A dp sweep with ``trajectories: true`` also writes each run's trajectory as
``trajectories/<run_key>.csv``. A run that fails is recorded with its error
(``status: failed``) and is not run again
unless asked (``retry_failed``); a run whose worker or node was lost (``status: lost``) is
run again by the next call.

Each task asks Ray for ``resources.num_cpus`` CPUs and for the memory its solve holds
(:func:`agents.sweep_spec.run_memory_bytes`, about 5.2 GB on the paper grid), so Ray never
starts more solves on a node than its memory takes.

By default the sweep starts a local Ray on this machine's cores; ``address`` joins a
running cluster (``"auto"``, ``"HOST:6379"`` or ``"ray://HOST:10001"``), on whose every
node the package must be installed (``pip install "exms[sweep]"``). ``in_process`` runs
them one after another in this process instead, without Ray.
"""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path
from typing import Any

import pandas as pd

from agents.ray_runtime import INSTALL_HINT, import_ray, ray_session, wait_each
from agents.sweep_spec import Run, SweepError, SweepSpec, expand, load_spec, parse_spec
from agents.sweep_tasks import DP_METRICS, EVALUATE_METRICS, RUN_COLUMNS, execute_run
from exms_gym.cache import atomic_write

__all__ = ["INSTALL_HINT", "ResultsTable", "SweepError", "SweepSpec", "expand", "import_ray",
           "load_spec", "parse_spec", "run_sweep"]  # fmt: skip

INPUT_COLUMNS = ("kind", "mission", "cycle", "objective", "aux_kw", "grid", "costs",
                 "horizon_s", "policy", "vehicle", "vehicle_digest")  # fmt: skip
METRIC_COLUMNS = tuple(dict.fromkeys(DP_METRICS + EVALUATE_METRICS))


def _cell(v: Any) -> str:
    """A CSV cell on one line: None empty, lists and dicts as JSON, newlines folded."""
    if v is None:
        return ""
    if isinstance(v, list | tuple | dict):
        v = json.dumps(v)
    return " | ".join(str(v).splitlines())


class ResultsTable:
    """The results CSV of a sweep: a header, then one row per finished run, appended.

    Each row is written whole by one write and synced, so a crash loses no finished row;
    a line cut short by a crash is dropped when the table is opened again. The last row
    of a run key is the one that counts.
    """

    def __init__(self, path: str | Path, columns: list[str]):
        self.path = Path(path)
        self.columns = list(columns)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._repair()

    def _repair(self) -> None:
        if not self.path.is_file() or self.path.stat().st_size == 0:
            self._write_all([])
            return
        raw = self.path.read_bytes()
        cut = not raw.endswith(b"\n")
        if cut:  # a row cut short by a crash
            raw = raw[: raw.rfind(b"\n") + 1]
        text = raw.decode()
        header = next(csv.reader(io.StringIO(text)), [])
        if header == self.columns and not cut:
            return
        rows = list(csv.DictReader(io.StringIO(text)))
        # new columns (another spec's vehicle overrides) go after the table's own
        self.columns = header + [c for c in self.columns if c not in header]
        self._write_all(rows)

    def _write_all(self, rows: list[dict[str, Any]]) -> None:
        tmp = self.path.with_name(self.path.name + f".tmp{os.getpid()}")
        with open(tmp, "w", newline="") as f:
            w = csv.DictWriter(f, self.columns, extrasaction="ignore", lineterminator="\n")
            w.writeheader()
            w.writerows(rows)
            f.flush()
            os.fsync(f.fileno())
        tmp.replace(self.path)

    def append(self, row: dict[str, Any]) -> None:
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow([_cell(row.get(c)) for c in self.columns])
        fd = os.open(self.path, os.O_WRONLY | os.O_APPEND)
        try:
            os.write(fd, buf.getvalue().encode())
            os.fsync(fd)
        finally:
            os.close(fd)

    def statuses(self) -> dict[str, str]:
        """``{run_key: status}`` of the rows, the last row of a key winning."""
        with open(self.path, newline="") as f:
            return {r["run_key"]: r.get("status", "") for r in csv.DictReader(f) if r["run_key"]}

    def frame(self, keys: list[str] | None = None) -> pd.DataFrame:
        """The table, one row per run key (the last), in ``keys``' order when given."""
        text = {c: str for c in ("run_key", "error", "node_id", "policy", "cycle", "status",
                                 "vehicle", "vehicle_digest")}  # fmt: skip
        df = pd.read_csv(self.path, dtype=text)
        df[list(text)] = df[list(text)].fillna("")
        df = df.drop_duplicates("run_key", keep="last").set_index("run_key", drop=False)
        if keys is not None:
            df = df.loc[[k for k in keys if k in df.index]]
        return df.reset_index(drop=True)


def _columns(spec: SweepSpec) -> list[str]:
    overrides = [f"vehicle.{k}" for k in spec.overrides]
    return ["run_key", *INPUT_COLUMNS, *overrides, *METRIC_COLUMNS, "memory_gb", *RUN_COLUMNS]


def _row(run: Run, rec: dict[str, Any]) -> dict[str, Any]:
    return {"run_key": run.key, **run.inputs, "memory_gb": round(run.memory_bytes / 1e9, 3),
            **rec}  # fmt: skip


def _progress(total: int, enabled: bool):
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    return Progress(TextColumn("sweep {task.fields[failed]} failed"), BarColumn(),
                    MofNCompleteColumn(), TimeElapsedColumn(), TimeRemainingColumn(),
                    disable=not enabled)  # fmt: skip


def _check_fits(ray, runs: list[Run], spec: SweepSpec) -> None:
    """Refuse runs no node of the cluster can take (Ray would wait for them forever)."""
    nodes = [n["Resources"] for n in ray.nodes() if n.get("Alive")]
    need = {"CPU": float(spec.resources.num_cpus), **spec.resources.custom}
    mem = max(r.memory_bytes for r in runs)
    for node in nodes:
        if node.get("memory", 0.0) >= mem and all(node.get(k, 0.0) >= v for k, v in need.items()):
            return
    have = [{k: node.get(k, 0.0) for k in ("CPU", "memory", *spec.resources.custom)}
            for node in nodes]  # fmt: skip
    raise SweepError(f"no node of the cluster can take a run asking for {need} and "
                     f"{mem / 1e9:.2f} GB of memory; the nodes have {have}")  # fmt: skip


def _on_ray(ray, todo: list[Run], spec: SweepSpec, done, bar) -> None:
    _check_fits(ray, todo, spec)
    remote = ray.remote(execute_run)
    opts: dict[str, Any] = {"num_cpus": spec.resources.num_cpus, "max_retries": 1}
    if spec.resources.custom:
        opts["resources"] = dict(spec.resources.custom)
    if spec.resources.spread:
        opts["scheduling_strategy"] = "SPREAD"
    pending = {remote.options(**opts, memory=r.memory_bytes).remote(r.payload): r
               for r in todo}  # fmt: skip

    def ended(run: Run, ref) -> None:
        try:
            rec = ray.get(ref)
        except ray.exceptions.RayError as err:  # the worker or its node was lost
            rec = {"status": "lost", "error": f"{type(err).__name__}: {err}"}
        done(run, rec)
        bar()

    wait_each(ray, pending, ended)


def run_sweep(
    spec: SweepSpec | str | Path, out: str | Path, address: str | None = None,
    progress: bool = True, *, num_cpus: int | None = None, in_process: bool = False,
    retry_failed: bool = False,
) -> pd.DataFrame:  # fmt: skip
    """Run every run of ``spec`` not yet in ``out/results.csv``; return the spec's rows.

    Args:
        spec: a :class:`SweepSpec` or the path of a spec YAML file.
        out: the sweep's folder (``results.csv``, ``errors/<run_key>.txt``).
        address: ``None`` starts a local Ray (``num_cpus`` cores, default all) unless one is
            running in this process already; else the cluster to join.
        progress: show a progress bar.
        in_process: run one after another in this process, without Ray.
        retry_failed: run again the runs recorded as failed.

    Returns:
        One row per run of the spec found in the table, in the spec's order.

    Raises:
        SweepError: an invalid spec, Ray missing, or a run no node can take.
    """
    if not isinstance(spec, SweepSpec):
        spec = load_spec(spec)
    runs = list({r.key: r for r in expand(spec)}.values())  # an axis value given twice runs once
    out = Path(out)
    table = ResultsTable(out / "results.csv", _columns(spec))
    old = table.statuses()
    skip = {"ok"} if retry_failed else {"ok", "failed"}
    todo = [r for r in runs if old.get(r.key) not in skip]
    counts = {"failed": 0}

    def done(run: Run, rec: dict[str, Any]) -> None:
        trace = rec.pop("traceback", None)
        if trace:
            (out / "errors").mkdir(exist_ok=True)
            (out / "errors" / f"{run.key}.txt").write_text(trace)
        traj = rec.pop("trajectory", None)
        if traj is not None:  # written before the row, so that a row's file is there
            (out / "trajectories").mkdir(exist_ok=True)
            file = out / "trajectories" / f"{run.key}.csv"
            atomic_write(file, lambda f: pd.DataFrame(traj).to_csv(f, index=False))
        counts["failed"] += rec["status"] != "ok"
        table.append(_row(run, rec))

    if todo:
        with _progress(len(todo), progress) as bars:
            task = bars.add_task("sweep", total=len(todo), failed=0)

            def advance() -> None:
                bars.update(task, advance=1, failed=counts["failed"])

            if in_process:
                for run in todo:
                    done(run, execute_run({**run.payload, "num_cpus": None}))
                    advance()
            else:
                with ray_session(address, num_cpus) as ray:
                    _on_ray(ray, todo, spec, done, advance)
    df = table.frame([r.key for r in runs])
    return _gap_to_dp(df, spec) if spec.kind == "evaluate" and "dp" in spec.policies else df


def _gap_to_dp(df: pd.DataFrame, spec: SweepSpec) -> pd.DataFrame:
    """``gap_to_dp_pct`` of each evaluate row against the ``dp`` row of the same inputs:
    100 (J - J_DP) / J_DP, both SOC-corrected (as :mod:`agents.evaluate`)."""
    cols = [c for c in (*INPUT_COLUMNS, *(f"vehicle.{k}" for k in spec.overrides)) if c != "policy"]
    same = [tuple(str(v) for v in row) for row in df[cols].itertuples(index=False)]
    j = df["objective_value_soc_corrected"].astype(float)
    ok_dp = ((df["policy"] == "dp") & (df["status"] == "ok")).tolist()
    ref = {k: v for k, v, ok in zip(same, j, ok_dp, strict=True) if ok}
    j_dp = pd.Series([ref.get(k, float("nan")) for k in same], index=df.index)
    return df.assign(gap_to_dp_pct=100.0 * (j - j_dp) / j_dp)
