"""Several cores for one certificate: the level kernels release the GIL (numba ``nogil``, and the
ahead-of-time compiled copies likewise), so plain Python threads run independent parts side by side.

A call is split into contiguous ranges of its work items (rows of the union window, slots, altitude layers)
with about equal weight (:func:`split`, :func:`ranges_for`), and the parts, or independent calls (the chains'
DP passes), are run together (:func:`run_all`). Each value is still computed by exactly one thread from the same inputs, so
the results are bit-identical for any thread count (``tests/test_bounds.py`` checks 1 against 3 threads).
The thread count is :func:`uav_secrecy.pools.kernel_threads` (``NUMBA_NUM_THREADS``, else the cores).

Example
-------
>>> import numpy as np
>>> split(np.array([5.0, 1.0, 1.0, 1.0, 1.0, 1.0]), 2)
[(0, 1), (1, 6)]
>>> run_all([lambda: 1, lambda: 2])
[1, 2]
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Callable, Sequence

import numpy as np

from ..pools import kernel_threads

__all__ = ["MIN_SPLIT_WORK", "ranges_for", "run_all", "split", "threads"]

#: calls with less work than this (boxes or cells) run in the calling thread: a thread hand-off costs tens
#: of microseconds
MIN_SPLIT_WORK = 20_000
#: ranges per thread in :func:`split` (uneven costs per item then even out across the threads)
CHUNKS_PER_THREAD = 4

_lock = threading.Lock()
_pool: ThreadPoolExecutor | None = None
_pool_size = 0


def _forget_pool_in_child() -> None:
    """A forked child has none of its parent's threads: it must not reuse the parent's executor."""
    global _pool, _pool_size, _lock
    _lock = threading.Lock()
    _pool, _pool_size = None, 0


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_pool_in_child)


def threads() -> int:
    """Threads the certificate uses (:func:`uav_secrecy.pools.kernel_threads`)."""
    return kernel_threads()


def _executor(n: int) -> ThreadPoolExecutor:
    global _pool, _pool_size
    with _lock:
        if _pool is None or _pool_size != n:
            if _pool is not None:
                _pool.shutdown(wait=False)
            _pool = ThreadPoolExecutor(max_workers=n, thread_name_prefix="uav-secrecy-kernel")
            _pool_size = n
        return _pool


def run_all(calls: Sequence[Callable[[], Any]]) -> list[Any]:
    """Results of the zero-argument ``calls``, in order; run on :func:`threads` threads (the calling one
    when there is one call or one thread). An exception of a call is raised here."""
    n = threads()
    if n <= 1 or len(calls) <= 1:
        return [c() for c in calls]
    pool = _executor(n)   # one executor per thread count, whatever the number of calls
    futures = [pool.submit(c) for c in calls[1:]]
    first = calls[0]()
    return [first] + [f.result() for f in futures]


def split(weights: np.ndarray, parts: int) -> list[tuple[int, int]]:
    """At most ``parts`` contiguous, non-empty ranges ``(lo, hi)`` covering ``0 .. len(weights)``, each with
    about ``sum(weights) / parts`` of the weight (the cuts fall between items)."""
    n = int(len(weights))
    if n == 0:
        return []
    parts = max(1, min(int(parts), n))
    cum = np.cumsum(np.asarray(weights, dtype=float))
    total = float(cum[-1])
    if parts == 1 or total <= 0.0:
        return [(0, n)]
    cuts = np.searchsorted(cum, total * np.arange(1, parts) / parts, side="left") + 1
    edges = np.unique(np.concatenate([[0], np.clip(cuts, 1, n - 1), [n]]))
    return [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:])]


def ranges_for(weights: np.ndarray) -> list[tuple[int, int]]:
    """The ranges one kernel call is split into: one range when the work is small or there is one thread,
    else :data:`CHUNKS_PER_THREAD` per thread (:func:`split`)."""
    n = threads()
    if n <= 1 or float(np.sum(weights)) < MIN_SPLIT_WORK:
        return [(0, int(len(weights)))]
    return split(weights, n * CHUNKS_PER_THREAD)
