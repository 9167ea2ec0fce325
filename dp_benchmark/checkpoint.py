"""Checkpoints of the backward pass, so that an interrupted solve resumes where it stopped.

A checkpoint is a folder, named by the digest of the problem (:func:`problem_key`), that
holds the arrays the backward pass fills stage by stage — the cost-to-go (float32), the
policy (uint16, when it is stored) and the viable T_gen bound (float64) — as ``.npy``
files of their full shape, and ``state.json``: the last stage completed, the scalars the
loop carries from one stage to the next (the cost-to-go scale of the tie tolerance, the
evaluation count, the time spent so far) and a CRC-32 of every block of stages written.

The backward pass solves the stages from the last to the first, so the stages completed
since the previous save form one block of whole leading-axis slices, which the backward
pass no longer changes: a save writes that block into the files on a writer thread while
the backward pass goes on (straight from the arrays in memory, no copy and no mapping, so
the process's memory does not grow) and only then replaces ``state.json`` atomically. A
run killed at any moment leaves a state that describes data already written; after a
crash of the machine, a block the system had not yet written back fails its CRC. A save
that fails (a full disk) is one warning line, and the solve goes on without checkpoints. Resuming reads the completed stages back into the freshly allocated
arrays, checks their CRCs and carries on from the next stage with the saved scalars: the
result is bit-identical to an uninterrupted solve. A checkpoint that does not read back
(a missing or short file, a CRC or a key that does not match) is one warning line and
the solve starts over.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import time
import zlib
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from exms_gym.cache import CacheDamaged, atomic_write, load_or_none
from exms_gym.digest import digest

log = logging.getLogger(__name__)

__all__ = [
    "CHECKPOINT_EVERY_S",
    "BackwardCheckpoint",
    "Checkpointing",
    "LoopState",
    "SolveInterrupted",
    "problem_key",
]

# Seconds of backward pass between two saves: a kill loses at most this much work, and a
# save (a few MB per stage on the paper grid, written and flushed) stays a small fraction.
CHECKPOINT_EVERY_S = 30.0
_ARRAYS = ("cost_to_go", "policy", "t_viable")
_VERSION = 1


def problem_key(model: Any, axes: Any, st: Any, box: np.ndarray, *parts: Any) -> str:
    """The digest of a backward pass's inputs: the stage model's demand and limits, the
    grid, the SOC tables, the reachable box (which sums up every stage's T side) and
    ``parts`` (the penalty slopes, the kernel, the tie tolerance, the solver's source, and
    whatever the caller adds, e.g. the vehicle configuration's digest)."""
    limits = [getattr(model, name) for name in ("dt_s", "soc_min", "soc_max", "soc_initial",
              "soc_final_min", "soc_final_max", "t0_c", "t_gen_initial_c", "t_gen_max_c")]  # fmt: skip
    return digest(
        type(model).__name__, limits, np.asarray(model.p_req_w), axes.soc, axes.temp_c,
        axes.p_batt_w, st.s_idx, st.s_w, st.u_lo, st.u_hi, box, list(parts), length=20,
    )  # fmt: skip


@dataclass(frozen=True)
class Checkpointing:
    """Where and how :func:`dp_benchmark.solver.solve` checkpoints its backward pass.

    Attributes:
        folder: the folder of checkpoints; a problem's is ``folder/<its digest>``.
        resume: resume from a checkpoint of the same problem; ``False`` starts over.
        every_s: seconds of backward pass between two saves.
        key: what the caller adds to the problem's digest (JSON values or arrays), e.g.
            the vehicle configuration's digest, which the solver does not see.
    """

    folder: Path
    resume: bool = True
    every_s: float = CHECKPOINT_EVERY_S
    key: Any = None


class LoopState(dict):
    """The scalars of the backward loop at a stage boundary (a JSON-able dict):
    ``next_stage`` (the stage to solve next, −1 when all are done), ``scale_next`` (the
    cost-to-go scale of the tie tolerance), ``evaluations``, ``elapsed_s``, ``temp_side_s``."""


class BackwardCheckpoint:
    """The checkpoint of one problem's backward pass in ``folder`` (see the module text).

    Args:
        folder: the checkpoint's folder (created on the first save).
        key: the problem's digest (:func:`problem_key`); a checkpoint of another key is
            not resumed.
        every_s: seconds of backward pass between two saves.
        resume: resume from a checkpoint found in ``folder``; ``False`` discards it.
    """

    def __init__(self, folder: str | Path, key: str, every_s: float = CHECKPOINT_EVERY_S,
                 resume: bool = True) -> None:  # fmt: skip
        self.folder = Path(folder)
        self.key = key
        self.every_s = float(every_s)
        self.resume = resume
        self.enabled = True  # False once a save failed (the solve goes on without)
        self.save_s = 0.0  # time the backward pass spent in saves, this run
        self.write_s = 0.0  # time the writes took (mostly on the writer thread)
        self.saves = 0
        self._blocks: list[list[int]] = []  # [k_lo, k_hi, crc per array] saved so far
        self._saved_from: int | None = None  # lowest stage saved (None: no file yet)
        self._last = time.perf_counter()
        self._writer: ThreadPoolExecutor | None = None
        self._pending: Future | None = None
        self._failed: OSError | None = None

    # -- resume -------------------------------------------------------------------------
    def restore(self, arrays: dict[str, np.ndarray | None]) -> LoopState | None:
        """Read the completed stages of a checkpoint into ``arrays`` (the backward pass's
        fresh ``cost_to_go``, ``policy`` and ``t_viable``) and return the loop's state, or
        ``None`` (nothing to resume: no checkpoint, ``resume=False``, or a damaged one,
        which is one warning line; either way the folder is cleared for a fresh start)."""
        state = None
        if self.resume:
            state = load_or_none(
                self.folder / "state.json",
                lambda f: self._read(f, arrays),
                "DP checkpoint",
                "starting the solve over",
            )
        if state is None:
            shutil.rmtree(self.folder, ignore_errors=True)
            return None
        self._last = time.perf_counter()
        return state

    def _read(self, file: Path, arrays: dict[str, np.ndarray | None]) -> LoopState:
        saved = json.loads(file.read_text())
        if saved.get("version") != _VERSION or saved.get("key") != self.key:
            raise CacheDamaged(f"of another problem or solver version ({saved.get('key')})")
        present = saved["arrays"]  # in the order of the CRCs of every block
        if sorted(present) != sorted(n for n in _ARRAYS if arrays.get(n) is not None):
            raise CacheDamaged(f"a checkpoint of the arrays {present}")
        blocks = saved["blocks"]
        # check every block first (through a one-stage buffer), so that a damaged
        # checkpoint leaves the arrays as they were; then read the blocks into them
        for k_lo, k_hi, *crcs in blocks:
            for name, crc in zip(present, crcs, strict=True):
                if self._crc(name, arrays[name], k_lo, k_hi) != crc:  # type: ignore[arg-type]
                    raise CacheDamaged(f"{name}.npy: stages {k_lo}-{k_hi - 1} do not match")
        for k_lo, k_hi, *_ in blocks:
            for name in present:
                self._read_block(name, arrays[name], k_lo, k_hi)  # type: ignore[arg-type]
        self._blocks = [list(b) for b in blocks]
        self._saved_from = int(saved["state"]["next_stage"]) + 1
        return LoopState(saved["state"])

    def _crc(self, name: str, full: np.ndarray, k_lo: int, k_hi: int) -> int:
        """The CRC-32 of stages [k_lo, k_hi) of ``name``'s file."""
        size = _stage_bytes(full)
        k_hi = min(k_hi, full.shape[0])
        buf = bytearray(size)
        crc = 0
        with open(self.folder / f"{name}.npy", "rb") as f:
            f.seek(_data_offset(f, full) + k_lo * size)
            for _ in range(k_lo, k_hi):
                if f.readinto(buf) != size:
                    raise CacheDamaged(f"{name}.npy is shorter than its stages")
                crc = zlib.crc32(buf, crc)
        return crc

    def _read_block(self, name: str, full: np.ndarray, k_lo: int, k_hi: int) -> None:
        view = full[k_lo:k_hi].data.cast("B")
        with open(self.folder / f"{name}.npy", "rb") as f:
            f.seek(_data_offset(f, full) + k_lo * _stage_bytes(full))
            if f.readinto(view) != view.nbytes:
                raise CacheDamaged(f"{name}.npy is shorter than its stages")

    # -- save ---------------------------------------------------------------------------
    def due(self) -> bool:
        """Whether ``every_s`` seconds have passed since the last save (or the start)."""
        return self.enabled and time.perf_counter() - self._last >= self.every_s

    def save(self, arrays: dict[str, np.ndarray | None], state: LoopState, wait: bool = False):
        """Save the stages completed since the last save (``state["next_stage"] + 1`` up
        to there): written into the files, then ``state.json`` replaced, on a writer
        thread while the backward pass goes on (those stages no longer change), or before
        returning with ``wait``. A save waits for the previous one to end first."""
        t0 = time.perf_counter()
        self._wait()
        if not self.enabled:
            return
        present = {name: a for name, a in arrays.items() if a is not None}
        k_lo = int(state["next_stage"]) + 1
        k_hi = self._saved_from
        self._saved_from = k_lo
        job = (present, k_lo, k_hi, dict(state))
        if wait:
            self._write(*job)
            self._report()
        else:
            if self._writer is None:
                self._writer = ThreadPoolExecutor(max_workers=1)
            self._pending = self._writer.submit(self._write, *job)
        self.saves += 1
        self.save_s += time.perf_counter() - t0
        self._last = time.perf_counter()

    def _write(self, present: dict[str, np.ndarray], k_lo: int, k_hi: int | None,
               state: dict) -> None:  # fmt: skip
        try:
            t0 = time.perf_counter()
            first = next(iter(present.values()))
            if k_hi is None:  # the first save: the files, their data still holes
                self.folder.mkdir(parents=True, exist_ok=True)
                for name, a in present.items():
                    _create(self.folder / f"{name}.npy", a)
                k_hi = first.shape[0]
            if k_lo < k_hi:
                crcs = [self._write_block(name, a, k_lo, k_hi) for name, a in present.items()]
                self._blocks.append([k_lo, k_hi, *crcs])
            record = {"version": _VERSION, "key": self.key, "arrays": list(present),
                      "blocks": self._blocks, "state": state}  # fmt: skip
            text = json.dumps(record)
            atomic_write(self.folder / "state.json", lambda f: f.write_text(text))
            self.write_s += time.perf_counter() - t0
        except OSError as err:  # e.g. a full disk: the solve goes on without checkpoints
            self._failed = err

    def _wait(self) -> None:
        """Wait for the save on the writer thread, if any, and report its failure."""
        if self._pending is not None:
            self._pending.result()
            self._pending = None
        self._report()

    def _report(self) -> None:
        if self._failed is not None and self.enabled:
            log.warning("could not write the DP checkpoint %s (%s): the solve goes on without "
                        "checkpoints", self.folder, self._failed)  # fmt: skip
            self.enabled = False
            shutil.rmtree(self.folder, ignore_errors=True)

    def _write_block(self, name: str, a: np.ndarray, k_lo: int, k_hi: int) -> int:
        block = a[k_lo:k_hi].data.cast("B")
        with open(self.folder / f"{name}.npy", "r+b", buffering=0) as f:
            f.seek(_data_offset(f, a) + k_lo * _stage_bytes(a))
            done = 0
            while done < block.nbytes:
                done += f.write(block[done:])
        # not flushed to disk here (the system writes it back without holding the solve
        # up): a killed process loses nothing written, and after a crash of the machine
        # the CRCs tell a block that never reached the disk
        return zlib.crc32(block)

    def discard(self) -> None:
        """Remove the checkpoint (the solve is complete)."""
        self.close()
        shutil.rmtree(self.folder, ignore_errors=True)

    def close(self) -> None:
        """Wait for the last save and stop the writer thread."""
        try:
            self._wait()
        finally:
            if self._writer is not None:
                self._writer.shutdown()
                self._writer = None

    def disk_bytes(self) -> int:
        """The bytes the checkpoint's files hold on disk now."""
        if not self.folder.is_dir():
            return 0
        return sum(f.stat().st_blocks * 512 for f in self.folder.iterdir() if f.is_file())


def _stage_bytes(a: np.ndarray) -> int:
    return int(a[0].nbytes)


def _create(file: Path, a: np.ndarray) -> None:
    """An ``.npy`` file of ``a``'s dtype and shape whose data are still holes (sparse)."""
    with open(file, "wb") as f:
        np.lib.format.write_array_header_1_0(
            f, {"descr": np.lib.format.dtype_to_descr(a.dtype), "fortran_order": False,
                "shape": a.shape},
        )  # fmt: skip
        f.truncate(f.tell() + a.nbytes)


def _data_offset(f: Any, a: np.ndarray) -> int:
    """Where the data of the ``.npy`` file ``f`` start, after checking that its header
    holds ``a``'s dtype and shape and its size all of their data."""
    f.seek(0)
    if np.lib.format.read_magic(f) != (1, 0):
        raise CacheDamaged(f"{f.name}: not a version 1.0 .npy file")
    shape, fortran, dtype = np.lib.format.read_array_header_1_0(f)
    if tuple(shape) != a.shape or fortran or dtype != a.dtype:
        raise CacheDamaged(f"{f.name}: {dtype}{list(shape)}, not {a.dtype}{list(a.shape)}")
    offset = f.tell()
    if os.fstat(f.fileno()).st_size < offset + a.nbytes:
        raise CacheDamaged(f"{f.name} is shorter than its header says")
    return offset


class SolveInterrupted(KeyboardInterrupt):
    """The backward pass was interrupted; its completed stages are in the checkpoint."""

    def __init__(self, stages_done: int, n_stages: int, folder: Path) -> None:
        super().__init__(
            f"interrupted after {stages_done} of {n_stages} stages of the backward pass, "
            f"saved in {folder}"
        )
        self.stages_done, self.n_stages, self.folder = stages_done, n_stages, folder
