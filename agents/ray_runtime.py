"""Ray for the project's parallel runs (sweeps, evaluations): imported with a clear message
where it is missing, and started locally or joined to a cluster for the length of a run."""

from __future__ import annotations

import os
import socket
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from agents.sweep_spec import SweepError

__all__ = ["INSTALL_HINT", "LOCAL_OBJECT_STORE_BYTES", "check_reachable", "import_ray",
           "ray_session", "wait_each"]  # fmt: skip

INSTALL_HINT = 'Ray is not installed; install it with: pip install "exms[sweep]"'
# a local Ray's object store: the tasks' payloads and records are small (a mission's
# arrays, a row, a trajectory), and what Ray keeps for its store it does not give the
# tasks' memory
LOCAL_OBJECT_STORE_BYTES = 512 * 2**20
#: how long a cluster's address is given to answer before it is refused
REACH_TIMEOUT_S = 5.0


def import_ray():
    """The ``ray`` module, or a :class:`SweepError` that says how to install it."""
    try:
        import ray
    except ImportError:
        raise SweepError(INSTALL_HINT) from None
    return ray


def check_reachable(address: str, timeout_s: float = REACH_TIMEOUT_S) -> None:
    """Refuse, within ``timeout_s``, an address ``HOST:PORT`` or ``ray://HOST:PORT`` at
    which nothing listens (Ray itself would retry for minutes); ``auto`` and other forms
    are left to Ray.

    Raises:
        SweepError: naming the address and what the connection attempt said.
    """
    body = address.removeprefix("ray://")
    host, sep, port = body.rpartition(":")
    if not sep or not host or not port.isdigit():
        if address != "auto" and "://" not in address:
            raise SweepError(f"the Ray address {address!r} is not auto, "
                             "HOST:PORT or ray://HOST:PORT")  # fmt: skip
        return
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s).close()
    except OSError as err:
        raise SweepError(f"no Ray cluster answers at {address!r}: {err}; start "
                         "one there (ray start --head) or give its address") from None  # fmt: skip


@contextmanager
def ray_session(address: str | None = None, num_cpus: int | None = None) -> Iterator[Any]:
    """The ``ray`` module, initialized: the Ray already running in this process, else a
    new local one on ``num_cpus`` cores (default all) when ``address`` is ``None`` (never
    a cluster started on this machine by ``ray start`` or another process, which Ray
    would join and then refuse the core count), else the cluster at ``address``; one
    started here is shut down on leaving.

    Raises:
        SweepError: Ray is not installed, or no cluster answers at ``address``.
    """
    ray = import_ray()
    started = not ray.is_initialized()
    if started and address is None:  # "local": a Ray of its own, whatever else runs here
        ray.init(address="local", num_cpus=num_cpus or os.cpu_count(), include_dashboard=False,
                 log_to_driver=False, object_store_memory=LOCAL_OBJECT_STORE_BYTES)  # fmt: skip
    elif started and address is not None:
        check_reachable(address)
        try:
            ray.init(address=address, log_to_driver=False)
        except (ConnectionError, RuntimeError, ValueError) as err:
            raise SweepError(f"cannot join the Ray cluster at {address!r}: "
                             f"{' '.join(str(err).split())}") from None  # fmt: skip
    try:
        yield ray
    finally:
        if started:
            ray.shutdown()


def wait_each(ray, pending: dict[Any, Any], on_done: Callable[[Any, Any], None]) -> None:
    """Call ``on_done(item, ref)`` for each task of ``pending`` (its object ref -> its
    item) as it ends; the tasks not ended are cancelled when ``on_done`` raises or the
    wait is interrupted."""
    try:
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                on_done(pending.pop(ref), ref)
    finally:
        for ref in pending:
            ray.cancel(ref)
