"""Ray for the project's parallel runs (sweeps, evaluations): imported with a clear message
where it is missing, and started locally or joined to a cluster for the length of a run."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from agents.sweep_spec import SweepError

__all__ = ["INSTALL_HINT", "LOCAL_OBJECT_STORE_BYTES", "import_ray", "ray_session"]

INSTALL_HINT = 'Ray is not installed; install it with: pip install "exms[sweep]"'
# a local Ray's object store: the tasks' payloads and records are small (a mission's
# arrays, a row, a trajectory), and what Ray keeps for its store it does not give the
# tasks' memory
LOCAL_OBJECT_STORE_BYTES = 512 * 2**20


def import_ray():
    """The ``ray`` module, or a :class:`SweepError` that says how to install it."""
    try:
        import ray
    except ImportError:
        raise SweepError(INSTALL_HINT) from None
    return ray


@contextmanager
def ray_session(address: str | None = None, num_cpus: int | None = None) -> Iterator[Any]:
    """The ``ray`` module, initialized: the Ray already running in this process, else a
    local one on ``num_cpus`` cores (default all) when ``address`` is ``None``, else the
    cluster at ``address``; one started here is shut down on leaving.

    Raises:
        SweepError: Ray is not installed.
    """
    ray = import_ray()
    started = not ray.is_initialized()
    if started and address is None:
        ray.init(num_cpus=num_cpus or os.cpu_count(), include_dashboard=False,
                 log_to_driver=False, object_store_memory=LOCAL_OBJECT_STORE_BYTES)  # fmt: skip
    elif started:
        ray.init(address=address, log_to_driver=False)
    try:
        yield ray
    finally:
        if started:
            ray.shutdown()
