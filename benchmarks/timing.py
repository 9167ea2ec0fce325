"""The one timing policy of the benchmarks: the best of several runs, on a set number of threads.

Every figure a benchmark prints comes from :func:`best_of` (the minimum over ``repeat``
runs of ``number`` calls each, so that a run slowed down by another process on a shared
machine does not count), and every ratio sets two such figures against each other, taken
in the same process on the same number of threads (:func:`threads`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import numba

__all__ = ["best_of", "max_threads", "rate", "threads"]


def best_of(
    fn: Callable[[], object],
    repeat: int = 3,
    number: int = 1,
    setup: Callable[[], object] | None = None,
) -> float:
    """Seconds per call of ``fn``: the minimum over ``repeat`` runs of ``number`` calls.

    ``setup`` (untimed) runs before every run, e.g. to reset an environment. Nothing is
    warmed up here: call ``fn`` once first where it compiles or fills caches.
    """
    if repeat < 1 or number < 1:
        raise ValueError(f"repeat and number must be >= 1, got {repeat} and {number}")
    best = float("inf")
    for _ in range(repeat):
        if setup is not None:
            setup()
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, time.perf_counter() - t0)
    return best / number


def rate(count: float, seconds: float) -> float:
    """``count`` per second (inf for a zero time)."""
    return count / seconds if seconds > 0 else float("inf")


def max_threads() -> int:
    """The number of threads numba's parallel regions can use (``NUMBA_NUM_THREADS``)."""
    return int(numba.config.NUMBA_NUM_THREADS)


@contextmanager
def threads(n: int | None) -> Iterator[int]:
    """Run numba's parallel regions of this thread on ``n`` threads (``None``: all of
    them), then restore the previous setting. Yields the number of threads in use."""
    before = numba.get_num_threads()
    n = max_threads() if n is None else int(n)
    numba.set_num_threads(n)
    try:
        yield n
    finally:
        numba.set_num_threads(before)
