"""The certificate runs in its own low-priority process so it never holds the server's interpreter lock
(the bound's numba kernels do not release it) and can be cancelled by ending that process.

:class:`BoundRunner` keeps one warm worker process; :meth:`BoundRunner.run` sends it a job and waits;
:meth:`BoundRunner.cancel` ends a running job (its caller gets ``None``) and starts a fresh worker.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import threading
import time
from typing import Any

RESPAWN_IDLE_S = 1.0  # after a cancel, start the next worker once edits have paused this long


def _worker_main(conn) -> None:  # pragma: no cover - runs in the child process
    try:
        os.nice(10)  # the live solves in the server come first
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
    """One background worker process for certificates; newest job wins."""

    def __init__(self) -> None:
        self._ctx = mp.get_context("spawn")
        self._lock = threading.Lock()
        self._proc = None
        self._conn = None
        self._busy_token: object | None = None
        self._closed = False
        self._last_activity = 0.0
        self._spawn()

    def _spawn(self) -> None:
        parent, child = self._ctx.Pipe()
        proc = self._ctx.Process(target=_worker_main, args=(child,), daemon=True, name="uav-secrecy-bound")
        proc.start()
        child.close()
        self._proc, self._conn = proc, parent

    def _kill(self) -> None:
        """End the worker without waiting for it (the server's event loop must not block)."""
        proc, conn = self._proc, self._conn
        self._proc = self._conn = None
        if conn is not None:
            conn.close()
        if proc is not None and proc.is_alive():
            proc.terminate()
            threading.Thread(target=self._reap, args=(proc,), daemon=True).start()

    @staticmethod
    def _reap(proc) -> None:
        proc.join(5)
        if proc.is_alive():
            proc.kill()
            proc.join(5)

    def touch(self) -> None:
        """Note activity (an edit): a replacement worker starts only once the page has been quiet."""
        self._last_activity = time.monotonic()

    def _respawn_when_idle(self) -> None:
        def wait_then_spawn() -> None:
            while True:
                time.sleep(0.1)
                with self._lock:
                    if self._closed or self._proc is not None:
                        return
                    if time.monotonic() - self._last_activity >= RESPAWN_IDLE_S:
                        self._spawn()
                        return
        threading.Thread(target=wait_then_spawn, daemon=True).start()

    def cancel(self) -> None:
        """End the running job, if any (its :meth:`run` returns None). A fresh worker starts once no edit
        has arrived for ``RESPAWN_IDLE_S``, so its start-up never competes with a burst of edits."""
        with self._lock:
            if self._busy_token is None or self._closed:
                return
            self._busy_token = None
            self._kill()
        self.touch()
        self._respawn_when_idle()

    def run(self, job: dict[str, Any]) -> dict[str, Any] | None:
        """Run ``bound_payload(**job)`` in the worker (blocking; call it from a thread). Returns the result,
        or None if the job was cancelled by a newer one."""
        token = object()
        with self._lock:
            if self._closed:
                return None
            if self._busy_token is not None:  # a newer job supersedes the running one
                self._kill()
            if self._proc is None:
                self._spawn()
            self._busy_token = token
            conn = self._conn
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
        return result

    def close(self) -> None:
        with self._lock:
            self._closed = True
            self._busy_token = None
            self._kill()
