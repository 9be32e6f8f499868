"""Run the cases of a study: local process pool (default) or a Dask distributed cluster.

Each case runs inside :func:`run_case`, which never raises for a failing solve: the exception type
and message (plus the last traceback lines) are returned as a ``failed`` record and the sweep goes
on. The parent process (the only writer) commits each record to the :class:`~.store.Store` as soon
as it arrives. Cases whose key is already in the store are skipped (``retry_failed=True`` reruns
the failed ones). On ``KeyboardInterrupt`` the pending work is cancelled, the workers are stopped,
every finished case is already committed, and the report says ``interrupted``.
"""

from __future__ import annotations

import importlib
import os
import re
import socket
import statistics
import time
import traceback
from collections import defaultdict
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np

from .. import __version__
from ..pools import share_kernel_threads, terminate_pool, watch_parent
from ..scenario import ScenarioError
from .spec import StudyCase, StudySpec, expand_cases
from .store import ARRAY_COLUMNS, Store

__all__ = ["DASK_FORMS", "DASK_TIMEOUT_S", "SweepReport", "connect_dask", "parse_dask_address", "run_case", "run_cases",
           "run_study", "summarize", "watch_parent"]

Progress = Callable[[int, int, Mapping[str, Any] | None], None]

_SCALARS = ("average_secrecy_rate_bps_hz", "upper_bound_bps_hz", "gap", "duration_s", "slots", "wall_time_s",
            "iterations", "converged", "message")


def _resolve(solver: str) -> Callable[..., Any]:
    module, _, name = solver.partition(":")
    return getattr(importlib.import_module(module), name)


def _get(result: Any, d: Mapping[str, Any], name: str) -> Any:
    if hasattr(result, name):
        return getattr(result, name)
    return d.get(name)


def run_case(case: StudyCase) -> dict[str, Any]:
    """Solve one case and return its store record; exceptions become a ``failed`` record."""
    started = time.time()
    t0 = time.perf_counter()
    rec: dict[str, Any] = {
        "case_key": case.key, "scheme": case.scheme, "mode": case.mode, "method": case.method,
        "solver": case.solver, "solver_options_json": dict(case.solver_options), "scenario_json": case.scenario_json,
        "worker": f"{socket.gethostname()}:{os.getpid()}", "started_at": started, "package_version": __version__,
    }
    try:
        solve = _resolve(case.solver)
        result = solve(case.scenario(), scheme=case.scheme, mode=case.mode, method=case.method,
                       **dict(case.solver_options))
        d = result.to_dict() if hasattr(result, "to_dict") else dict(result)
        for name in _SCALARS:
            rec[name] = _get(result, d, name)
        rec["solver_status"] = _get(result, d, "status")
        for name in ARRAY_COLUMNS:
            value = _get(result, d, name)
            rec[name] = None if value is None else np.asarray(value, dtype=float)
        rec["result_json"] = {k: v for k, v in d.items() if k not in ARRAY_COLUMNS}
        rec["status"] = "ok"
    except Exception as exc:  # recorded, not raised: the sweep goes on
        tb = traceback.format_exception(type(exc), exc, exc.__traceback__)
        rec["status"] = "failed"
        rec["error_type"] = type(exc).__name__
        rec["error"] = (" ".join(str(exc).split()) or type(exc).__name__)[:2000]
        rec["result_json"] = {"traceback": "".join(tb[-6:])[-4000:]}
    rec["case_time_s"] = time.perf_counter() - t0
    rec["finished_at"] = time.time()
    return rec


def _crash_record(case: StudyCase, exc: BaseException) -> dict[str, Any]:
    now = time.time()
    return {"case_key": case.key, "scheme": case.scheme, "mode": case.mode, "method": case.method,
            "solver": case.solver, "solver_options_json": dict(case.solver_options),
            "scenario_json": case.scenario_json, "status": "failed", "error_type": type(exc).__name__,
            "error": f"worker died while solving this case twice ({exc}); rerun with --retry-failed",
            "started_at": now, "finished_at": now, "package_version": __version__}


@dataclass
class SweepReport:
    """What a sweep did. ``summary`` is :func:`summarize` of the whole study after the run."""

    study: str
    store: str
    total: int
    skipped: int
    ran: int = 0
    ok: int = 0
    failed: int = 0
    interrupted: bool = False
    wall_time_s: float = 0.0
    backend: str = "local"
    workers: int = 1
    failures: list[dict[str, str]] = field(default_factory=list)
    summary: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


# --------------------------------------------------------------------------- #
def run_cases(cases: list[StudyCase], store: Store, *, jobs: int | None = None, dask: Any = None,
              progress: Progress | None = None, replace: bool = False, report: SweepReport | None = None
              ) -> SweepReport:
    """Run ``cases`` (all of them; skipping is the caller's job) and commit each record."""
    report = report or SweepReport(study="", store=str(store.path), total=len(cases), skipped=0)
    by_key = {c.key: c for c in cases}
    t0 = time.perf_counter()
    done = 0

    def finish(rec: Mapping[str, Any]) -> None:
        nonlocal done
        store.put(rec, replace=replace)
        done += 1
        report.ran += 1
        if rec["status"] == "ok":
            report.ok += 1
        else:
            report.failed += 1
            if len(report.failures) < 50:
                report.failures.append({"case_key": rec["case_key"], "label": by_key[rec["case_key"]].label,
                                        "error": f"{rec.get('error_type')}: {rec.get('error')}"})
        if progress:
            progress(done, len(cases), rec)

    if progress:
        progress(0, len(cases), None)
    try:
        if dask is not None:
            report.backend = "dask"
            _run_dask(cases, dask, finish, report)
        else:
            jobs = jobs or os.cpu_count() or 1
            report.workers = jobs
            if jobs <= 1 or len(cases) <= 1:
                report.workers = 1
                for case in cases:
                    finish(run_case(case))
            else:
                _run_pool(cases, jobs, finish)
    except KeyboardInterrupt:
        report.interrupted = True
    report.wall_time_s = time.perf_counter() - t0
    return report




def _new_pool(jobs: int) -> ProcessPoolExecutor:
    """A process pool whose workers exit when this process dies (see :func:`watch_parent`)."""
    import threading

    on_main_thread = threading.current_thread() is threading.main_thread()
    return ProcessPoolExecutor(max_workers=jobs, initializer=_worker_init,
                               initargs=(os.getpid(), on_main_thread, jobs))


def _worker_init(parent_pid: int, deathsig: bool, jobs: int) -> None:
    """Pool initializer: exit with the parent (:func:`watch_parent`); share the cores' kernel threads."""
    watch_parent(parent_pid, 0.5, deathsig)
    share_kernel_threads(jobs)


def _run_pool(cases: list[StudyCase], jobs: int, finish: Callable[[Mapping[str, Any]], None]) -> None:
    queue = list(reversed(cases))  # pop() from the end keeps the spec order
    window = 2 * jobs
    crashes: dict[str, int] = defaultdict(int)
    pool = _new_pool(jobs)
    pending: dict[Future, StudyCase] = {}
    try:
        while queue or pending:
            while queue and len(pending) < window:
                case = queue.pop()
                pending[pool.submit(run_case, case)] = case
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            broken = False
            for fut in done:
                case = pending.pop(fut)
                try:
                    rec = fut.result()
                except BrokenProcessPool as exc:  # a worker died (segfault, OOM kill): retry once
                    broken = True
                    crashes[case.key] += 1
                    if crashes[case.key] >= 2:
                        finish(_crash_record(case, exc))
                    else:
                        queue.append(case)
                    continue
                finish(rec)
            if broken:
                for fut, case in pending.items():
                    queue.append(case)
                pending.clear()
                pool.shutdown(wait=False, cancel_futures=True)
                pool = _new_pool(jobs)
    except BaseException:
        terminate_pool(pool, grace_s=0.0)
        raise
    pool.shutdown(wait=True)


DASK_FORMS = "tcp://HOST:PORT or local[:N]"
DASK_TIMEOUT_S = 60.0
_DASK_SCHEMES = ("tcp", "tls")


def parse_dask_address(address: Any) -> tuple[str, Any]:
    """Check a ``--dask`` address without connecting: ``("local", N)`` or ``("remote", "tcp://HOST:PORT")``.

    Accepted: ``local`` (one worker per core), ``local:N`` (N >= 1 workers), ``tcp://HOST:PORT`` or
    ``tls://HOST:PORT`` (PORT 1-65535; ``[::1]`` for IPv6), and ``HOST:PORT`` (taken as tcp). Anything
    else raises a one-line :class:`ScenarioError` naming the expected form.
    """
    from urllib.parse import urlsplit

    text = "" if address is None else str(address)

    def bad(problem: str) -> ScenarioError:
        return ScenarioError("--dask", f"{problem}; use {DASK_FORMS} (e.g. tcp://127.0.0.1:8786 or local:4)")

    if not text.strip():
        raise bad("the address is empty")
    if text != text.strip() or any(ch.isspace() for ch in text):
        raise bad(f"address {text!r} contains white space")
    if text == "local":
        return "local", os.cpu_count() or 1
    if text.startswith("local:"):
        n = text.split(":", 1)[1]
        if not re.fullmatch(r"[+-]?[0-9]+", n):
            raise bad(f"'{text}': the number of workers {n!r} is not a whole number")
        if int(n) < 1:
            raise ScenarioError("--dask", f"'{text}' asks for {int(n)} workers, a LocalCluster needs at least 1; "
                                          "use local:N with N >= 1 (or plain local for one per core)")
        return "local", int(n)
    full = text if "://" in text else f"tcp://{text}"
    scheme = full.split("://", 1)[0]
    if scheme not in _DASK_SCHEMES:
        raise bad(f"'{text}' is not a Dask scheduler address (unsupported protocol '{scheme}://')")
    try:
        parts = urlsplit(full)
        port = parts.port
    except ValueError:
        raise bad(f"'{text}' has no valid port number") from None
    if parts.path or parts.query or parts.fragment or parts.username or parts.password:
        raise bad(f"'{text}' is not of the form HOST:PORT")
    if not parts.hostname:
        raise bad(f"'{text}' has no host name")
    if port is None or not 1 <= port <= 65535:
        raise bad(f"'{text}' has no port number" if port is None else f"'{text}': port {port} is outside 1-65535")
    return "remote", full


def _wait_for_workers(client: Any, timeout_s: float, where: str, close: Callable[[], None]) -> None:
    """Up to ``timeout_s`` for at least one running worker; else close and raise a one-line ScenarioError."""
    try:
        if client.scheduler_info().get("workers"):
            return
    except Exception:  # noqa: BLE001 - fall through to the bounded wait
        pass
    try:
        client.wait_for_workers(1, timeout=timeout_s)
    except (TimeoutError, OSError):
        close()
        raise ScenarioError("--dask", f"no Dask worker joined the scheduler at {where} within {timeout_s:g} s; "
                                      f"start workers with `dask worker {where}` (or raise --dask-timeout)") from None


def _probe_scheduler(address: str, timeout_s: float) -> None:
    """Open and close one Dask comm to ``address`` within ``timeout_s`` (tcp only), else a ScenarioError.

    ``Client(address, timeout=...)`` does not time out when something that is not a Dask scheduler
    accepts the connection and never answers (dask/distributed#8071, e.g. the dashboard port): the
    handshake read waits forever. ``asyncio.wait_for`` bounds it; the probe runs in its own thread and
    event loop so that it also works where a loop is already running (Jupyter).
    """
    import asyncio
    import threading

    from distributed.comm import connect

    async def probe() -> None:
        comm = await connect(address, timeout=timeout_s)
        await comm.close()

    outcome: dict[str, BaseException | None] = {}

    def run() -> None:
        try:
            asyncio.run(asyncio.wait_for(probe(), timeout_s + 1.0))
            outcome["error"] = None
        except BaseException as exc:  # noqa: BLE001 - reported below
            outcome["error"] = exc

    thread = threading.Thread(target=run, name="dask-probe", daemon=True)
    thread.start()
    thread.join(timeout_s + 10.0)
    exc = outcome.get("error", TimeoutError("no answer"))
    if exc is None:
        return
    if "error" not in outcome or (isinstance(exc, (asyncio.TimeoutError, TimeoutError)) and not str(exc)):
        why = f"no Dask handshake within {timeout_s:g} s, is it the scheduler's port and not the dashboard's?"
    else:
        why = " ".join(str(exc).split()) or type(exc).__name__
    raise ScenarioError("--dask", f"cannot connect to the Dask scheduler at {address} ({why}); start one with "
                                  "`dask scheduler` and `dask worker ADDRESS`, or check the address")


def connect_dask(dask: Any, *, timeout_s: float = DASK_TIMEOUT_S) -> tuple[Any, Callable[[], None]]:
    """A distributed Client for ``dask`` (a Client, an address like tcp://host:8786, or 'local[:N]').

    The address is checked first (:func:`parse_dask_address`); after connecting, waits up to
    ``timeout_s`` for at least one worker, so a scheduler without workers fails with a one-line
    :class:`ScenarioError` instead of hanging.
    """
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ScenarioError("--dask", "needs the optional Dask extra; install it with "
                                      "pip install 'uav-secrecy[dask]' (dask[distributed])") from None
    if isinstance(dask, Client):
        _wait_for_workers(dask, timeout_s, str(getattr(dask.scheduler, "address", "the scheduler")), lambda: None)
        return dask, lambda: None
    kind, target = parse_dask_address(dask)
    if kind == "local":
        cluster = LocalCluster(n_workers=target, threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(cluster)

        def close() -> None:
            client.close()
            cluster.close()

        _wait_for_workers(client, timeout_s, cluster.scheduler_address, close)
        return client, close
    if target.startswith("tcp://"):
        _probe_scheduler(target, timeout_s)
    try:
        client = Client(target, timeout=f"{timeout_s:g}s")
    except (OSError, TimeoutError) as exc:
        raise ScenarioError("--dask", f"cannot connect to the Dask scheduler at {target} ({exc}); start one with "
                                      "`dask scheduler` and `dask worker ADDRESS`, or check the address") from None
    _wait_for_workers(client, timeout_s, target, client.close)
    return client, client.close


def _run_dask(cases: list[StudyCase], dask: Any, finish: Callable[[Mapping[str, Any]], None],
              report: SweepReport) -> None:
    from distributed import as_completed

    client, close = connect_dask(dask)
    try:
        nthreads = sum(client.nthreads().values()) or 1
        report.workers = nthreads
        queue = list(reversed(cases))
        window = 2 * nthreads

        owner: dict[str, StudyCase] = {}

        def submit(case: StudyCase):
            fut = client.submit(run_case, case, key=f"uav-case-{case.key}-{time.time_ns()}", pure=False)
            owner[fut.key] = case
            return fut

        futures = [submit(queue.pop()) for _ in range(min(window, len(queue)))]
        ac = as_completed(futures)
        active = set(futures)
        try:
            for fut in ac:
                active.discard(fut)
                try:
                    rec = fut.result()
                except Exception as exc:  # worker lost etc.: run_case itself never raises
                    rec = _crash_record(owner[fut.key], exc)
                owner.pop(fut.key, None)
                finish(rec)
                fut.release()
                if queue:
                    nf = submit(queue.pop())
                    active.add(nf)
                    ac.add(nf)
        except BaseException:
            client.cancel(list(active))
            raise
    finally:
        close()


# --------------------------------------------------------------------------- #
def run_study(spec: StudySpec, store: Store, *, jobs: int | None = None, dask: Any = None,
              progress: Progress | None = None, retry_failed: bool = False,
              on_start: Callable[[int, int], None] | None = None) -> SweepReport:
    """Expand ``spec``, register it in ``store``, run the cases not yet stored, summarise.

    ``on_start(total, skipped)`` is called before the first case runs.
    """
    cases = expand_cases(spec)
    close = None
    if dask is not None:  # connect first: a bad address fails before anything is written
        dask, close = connect_dask(dask)
    try:
        store.register_study(spec.name, spec.to_dict(), cases, source=spec.source)
        finished = store.finished_keys(include_failed=not retry_failed)
        todo = [c for c in cases if c.key not in finished]
        report = SweepReport(study=spec.name, store=str(store.path), total=len(cases),
                             skipped=len(cases) - len(todo), backend="local" if dask is None else "dask")
        if on_start:
            on_start(report.total, report.skipped)
        if todo:
            run_cases(todo, store, jobs=jobs, dask=dask, progress=progress, replace=retry_failed, report=report)
    finally:
        if close is not None:
            close()
    report.summary = summarize(store, spec.name)
    return report


def summarize(store: Store, study: str | None = None) -> dict[str, Any]:
    """Counts, failures and medians of a study (or of the whole store)."""
    from .plots import matched_gains

    rows = list(store.rows(study))
    counts = defaultdict(int)
    rates: dict[tuple[str, str], list[float]] = defaultdict(list)
    times: list[float] = []
    failures: list[dict[str, str]] = []
    for r in rows:
        counts[r["status"]] += 1
        if r["status"] == "ok" and r["average_secrecy_rate_bps_hz"] is not None:
            rates[(r["scheme"], r["mode"])].append(r["average_secrecy_rate_bps_hz"])
        elif r["status"] != "ok" and len(failures) < 10:
            failures.append({"case_key": r["case_key"], "scheme": r["scheme"], "mode": r["mode"],
                             "error": f"{r['error_type']}: {r['error']}"})
        if r["case_time_s"] is not None:
            times.append(r["case_time_s"])
    gains = matched_gains(rows)
    by_mode: dict[str, dict[str, Any]] = {}
    for mode, items in gains.items():
        g = [x["gain"] for x in items]
        rel = [x["relative"] for x in items if x["relative"] is not None]
        by_mode[mode] = {"pairs": len(g), "median_gain_bps_hz": statistics.median(g) if g else None,
                         "median_relative_gain": statistics.median(rel) if rel else None,
                         "share_positive": sum(x > 1e-9 for x in g) / len(g) if g else None}
    return {
        "cases": len(rows), "ok": counts.get("ok", 0), "failed": counts.get("failed", 0),
        "failures": failures,
        "median_rate_bps_hz": {f"{s} / {m}": statistics.median(v) for (s, m), v in sorted(rates.items())},
        "gain_3d_over_2d": by_mode,
        "median_case_time_s": statistics.median(times) if times else None,
        "total_case_time_s": sum(times),
    }
