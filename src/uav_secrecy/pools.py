"""Process-pool helpers shared by the study runner and the reproduction: workers that exit when their
parent dies, and a pool that is ended at once (Ctrl-C, a crashed worker).

Example
-------
>>> from concurrent.futures import ProcessPoolExecutor
>>> pool = ProcessPoolExecutor(max_workers=1)
>>> terminate_pool(pool)        # nothing running: returns at once
"""

from __future__ import annotations

import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor

__all__ = ["kernel_threads", "share_kernel_threads", "terminate_pool", "watch_parent"]

_PR_SET_PDEATHSIG = 1


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else (the pid was reused)
        return False
    except OSError:  # pragma: no cover - unknown: assume alive
        return True
    return True


def kernel_threads() -> int:
    """Threads this process gives the compiled kernels: ``NUMBA_NUM_THREADS`` when set to a positive integer
    (as :func:`share_kernel_threads` does in pool workers), else the cores this process may run on."""
    try:
        n = int(os.environ.get("NUMBA_NUM_THREADS", "0"))
    except ValueError:
        n = 0
    if n > 0:
        return n
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def share_kernel_threads(jobs: int) -> int:
    """Give this (worker) process ``cores // jobs`` (at least 1) threads for the compiled parallel kernels.

    The certificate's kernels run on :func:`kernel_threads` threads, one per core by default; ``jobs``
    workers each doing that would run ``jobs x cores`` threads on ``cores`` cores, which is slower (the results
    are the same: the bounds use a deterministic work budget). Use in a pool initializer; returns the thread
    count set.
    """
    n = max(1, (os.cpu_count() or 1) // max(int(jobs), 1))
    os.environ["NUMBA_NUM_THREADS"] = str(n)   # read by kernel_threads, and by numba when first imported
    if "numba" in sys.modules:                 # a forked worker of a parent that imported it
        import numba

        n = min(n, int(numba.config.NUMBA_NUM_THREADS))
        numba.set_num_threads(n)
    return n


def watch_parent(parent_pid: int, poll_s: float = 0.5, deathsig: bool = True) -> None:
    """Make this (worker) process exit when ``parent_pid`` is gone; use as a pool ``initializer``.

    A worker of a process pool blocks on its task queue, so when the sweep's main process is killed
    (``kill -9 PID``, ``kill -TERM PID``) it would stay idle forever, reparented to init. Here:

    * on Linux, ``prctl(PR_SET_PDEATHSIG, SIGTERM)`` asks the kernel to send SIGTERM the moment the
      parent dies (only when ``deathsig``: the signal follows the parent *thread* that started the
      worker, so the pool must be created and used from the main thread);
    * everywhere, a daemon thread polls ``os.getppid()`` every ``poll_s`` seconds and calls
      ``os._exit`` once the parent changed (reparenting) or ``parent_pid`` no longer exists.

    Workers never write to the store (the parent is its only writer), so exiting at any point is safe.
    """
    import threading

    ppid0 = os.getppid()
    if deathsig and sys.platform.startswith("linux"):
        try:
            import ctypes
            import signal

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
        except Exception:  # noqa: BLE001 - the polling thread below still works
            pass

    def gone() -> bool:
        return os.getppid() != ppid0 or (parent_pid != ppid0 and not _pid_alive(parent_pid))

    if gone():  # the parent died before prctl took effect
        os._exit(1)

    def poll() -> None:
        while True:
            time.sleep(poll_s)
            if gone():
                os._exit(1)

    threading.Thread(target=poll, name="watch-parent", daemon=True).start()


def terminate_pool(pool: ProcessPoolExecutor, grace_s: float = 5.0) -> None:
    """Cancel the queued tasks and end the running workers now: SIGTERM, then SIGKILL for any worker still
    alive after ``grace_s`` (``0``: no waiting)."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    manager = getattr(pool, "_executor_manager_thread", None)
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        try:
            proc.terminate()
        except Exception:  # pragma: no cover - already gone
            pass
    if grace_s <= 0:
        return
    deadline = time.monotonic() + grace_s
    for proc in procs:
        try:
            proc.join(max(0.0, deadline - time.monotonic()))
            if proc.is_alive():
                proc.kill()
                proc.join(1.0)
        except Exception:  # pragma: no cover
            pass
    # the pool's manager thread sees its workers gone and closes its wake-up pipe; wait for that here, or the
    # interpreter's exit hook may write to the pipe while it closes (CPython 3.11: "OSError: Bad file descriptor")
    if manager is not None and manager.is_alive():
        manager.join(max(0.5, deadline - time.monotonic()))
