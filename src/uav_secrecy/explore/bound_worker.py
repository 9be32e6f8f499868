"""The certificate runs in its own low-priority process so that it never competes with the server's
interpreter (its Python-level loop holds the GIL between kernel calls) and can be cancelled by ending that
process.

:class:`BoundRunner` keeps a warm worker process and a warm spare; :meth:`BoundRunner.run` sends the
active worker a job and waits; :meth:`BoundRunner.cancel` ends a running job (its caller gets ``None``) by
ending its process, promotes the spare, and starts a new spare once the edits pause.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import threading
import time
from multiprocessing import resource_tracker
from typing import Any

RESPAWN_IDLE_S = 0.25  # after a cancel, start the replacement worker once edits have paused this long


def _worker_main(conn) -> None:  # pragma: no cover - runs in the child process
    try:
        os.nice(5)  # the live solves in the server come first (weight 1/3 of a normal process)
    except OSError:
        pass
    from .service import bound_payload

    try:  # load the compiled kernels now, before a job waits for them
        from ..scenario import load_scenario

        bound_payload(load_scenario("paper").to_dict(), "paper", "proposed", -1, seconds=0.001)
    except Exception:  # noqa: BLE001 - only a warm-up
        pass
    conn.send({"ready": True})
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        try:
            result = bound_payload(**job)
        except Exception as exc:  # noqa: BLE001 - reported as one line, never a traceback
            from ..scenario import ScenarioError

            if isinstance(exc, ScenarioError):
                result = {"edit": job.get("edit"), "status": "error", "error": str(exc)}
            else:
                msg = " ".join(str(exc).split())[:300]
                result = {"edit": job.get("edit"), "status": "internal", "error": f"internal error {type(exc).__name__}: {msg}"}
        try:
            conn.send(result)
        except (BrokenPipeError, OSError):
            return


class BoundRunner:
    """Worker processes for certificates: one active, one warm spare; newest job wins."""

    def __init__(self, spare: bool = True) -> None:
        self._ctx = mp.get_context("spawn")
        self._lock = threading.Lock()
        self._want_spare = spare
        self._active: tuple | None = None   # (process, connection)
        self._spare: tuple | None = None
        self._busy_token: object | None = None
        self._closed = False
        self._last_activity = 0.0
        self._maintaining = False
        self._active = self._start()
        self._maintain()

    # -- processes ---------------------------------------------------------- #
    def _start(self) -> tuple:
        parent, child = self._ctx.Pipe()
        proc = self._ctx.Process(target=_worker_main, args=(child,), daemon=True, name="uav-secrecy-bound")
        # the worker starts with SIGINT blocked (a signal mask survives fork and exec): Ctrl-C in a terminal
        # reaches the whole process group, and the server, not its workers, handles it (it ends them on shutdown).
        # Starting multiprocessing's resource tracker unblocks SIGINT, so it must be running before the block.
        resource_tracker.ensure_running()
        mask = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            proc.start()
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        child.close()
        return proc, parent

    def _end(self, worker: tuple | None, close: bool = True) -> None:
        """End a worker without waiting for it (the server's event loop must not block). ``close=False``
        when a thread is reading its connection: that thread sees EOF and closes it."""
        if worker is None:
            return
        proc, conn = worker
        if close:
            conn.close()
        if proc.is_alive():
            proc.terminate()
            threading.Thread(target=self._reap, args=(proc,), daemon=True).start()

    @staticmethod
    def _reap(proc) -> None:
        proc.join(5)
        if proc.is_alive():
            proc.kill()
            proc.join(5)

    def _maintain(self) -> None:
        """Start the missing workers (active, spare) once no edit has arrived for RESPAWN_IDLE_S."""
        with self._lock:
            if self._maintaining or self._closed:
                return
            self._maintaining = True

        def loop() -> None:
            while True:
                time.sleep(0.1)
                with self._lock:
                    if self._closed:
                        self._maintaining = False
                        return
                    missing_active = self._active is None
                    missing_spare = self._want_spare and self._spare is None
                    if not (missing_active or missing_spare):
                        self._maintaining = False
                        return
                    if time.monotonic() - self._last_activity < RESPAWN_IDLE_S:
                        continue
                    if missing_active:
                        self._active = self._start()
                    else:
                        self._spare = self._start()

        threading.Thread(target=loop, daemon=True).start()

    # -- public ------------------------------------------------------------- #
    def touch(self) -> None:
        """Note activity (an edit): replacement workers start only once the page has been quiet."""
        self._last_activity = time.monotonic()

    def cancel(self) -> None:
        """End the running job, if any (its :meth:`run` returns None); the spare becomes the active worker."""
        with self._lock:
            if self._busy_token is None or self._closed:
                return
            self._busy_token = None
            self._end(self._active, close=False)
            self._active, self._spare = self._spare, None
        self.touch()
        self._maintain()

    def run(self, job: dict[str, Any]) -> dict[str, Any] | None:
        """Run ``bound_payload(**job)`` in the active worker (blocking; call it from a thread). Returns the
        result, or None if the job was cancelled (by :meth:`cancel` or a newer job)."""
        token = object()
        with self._lock:
            if self._closed:
                return None
            if self._busy_token is not None:  # a newer job supersedes the running one
                self._end(self._active, close=False)
                self._active, self._spare = self._spare, None
            if self._active is None:
                self._active = self._start()
            self._busy_token = token
            worker = self._active
            conn = worker[1]
        self._maintain()
        try:
            conn.send(job)
            result = conn.recv()
            while isinstance(result, dict) and result.get("ready"):  # the worker's start-up message
                result = conn.recv()
        except (EOFError, OSError, BrokenPipeError):
            return None
        finally:
            with self._lock:
                if self._busy_token is token:
                    self._busy_token = None
                if self._active is not worker and self._spare is not worker:
                    conn.close()  # the worker was ended while this thread read from it
        return result

    @property
    def active_process(self):
        """The active worker process (tests)."""
        return None if self._active is None else self._active[0]

    def close(self) -> None:
        """End both workers (a running job's :meth:`run` returns None); safe to call more than once."""
        with self._lock:
            self._closed = True
            busy = self._busy_token is not None
            self._busy_token = None
            self._end(self._active, close=not busy)
            self._end(self._spare)
            self._active = self._spare = None
