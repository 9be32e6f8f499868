"""Independent computation cases behind the paper's figures, with a content-addressed cache.

A :class:`Case` is a small, hashable description (kind + parameters + scenario). Running it gives a
plain JSON-able dict. Cases run in a process pool; each finished case is written to
``<out>/cache/<kind>-<key>.json`` atomically, so a second run that changes nothing only reads files and
an interrupted run keeps everything that finished.

The key covers the case, the scenario, ``__version__`` and a fingerprint of the package's source code
(:func:`code_fingerprint`), so editing the solver in an editable install invalidates the cache instead
of silently reusing old results. Each cache file also keeps the time the case took to compute, so a
cached rerun still reports what the results cost.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import signal
import threading
import time
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

from .. import __version__
from ..fileio import atomic_write_text
from ..interrupts import checkpoint
from ..pools import share_kernel_threads, terminate_pool, watch_parent
from ..scenario import Scenario
from ..validation import PicklableError

__all__ = ["Case", "CaseCache", "CasesInterrupted", "RunStats", "code_fingerprint", "predicted_seconds", "run_case",
           "run_cases"]

#: cache file layout version (a file of another layout is recomputed)
CACHE_FORMAT = 2

#: package files that never run inside a case (drawing, reporting, command line, studies): editing them
#: keeps the cache. Everything else under ``src/uav_secrecy`` (``*.py`` and the preset ``*.toml``) is hashed.
PRESENTATION_FILES = ("experiments/figures.py", "experiments/reproduce.py", "experiments/__init__.py", "cli.py",
                      "progress.py", "plotting.py")
PRESENTATION_DIRS = ("studies", "explore")


def code_fingerprint(root: Path | str | None = None) -> str:
    """SHA-256 (20 hex digits) of the package's source files that can change a case's result.

    Parameters
    ----------
    root : package directory (default: the installed ``uav_secrecy`` package)

    Output
    ------
    Hex digest over the sorted relative paths and contents of every ``*.py`` / ``*.toml`` file under
    ``root`` except :data:`PRESENTATION_FILES` and :data:`PRESENTATION_DIRS`. With the default root the
    value is computed once per process.
    """
    if root is None:
        return _installed_fingerprint()
    root = Path(root)
    digest = hashlib.sha256()
    files = sorted(p for ext in ("*.py", "*.toml") for p in root.rglob(ext) if "__pycache__" not in p.parts)
    for path in files:
        rel = path.relative_to(root).as_posix()
        if rel in PRESENTATION_FILES or rel.split("/", 1)[0] in PRESENTATION_DIRS:
            continue
        digest.update(rel.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()[:20]


@functools.lru_cache(maxsize=1)
def _installed_fingerprint() -> str:
    return code_fingerprint(Path(__file__).resolve().parents[1])


@dataclass(frozen=True)
class Case:
    """One independent computation.

    kind : ``"static"`` | ``"region"`` | ``"mobile"``
    params : sorted tuple of (name, value) pairs (JSON scalars)
    scenario : the scenario dict (``Scenario.to_dict()``) as canonical JSON text
    """

    kind: str
    params: tuple[tuple[str, Any], ...]
    scenario_json: str = field(repr=False)

    @classmethod
    def make(cls, kind: str, scenario: Scenario, **params: Any) -> "Case":
        return cls(kind, tuple(sorted(params.items())), json.dumps(scenario.to_dict(), sort_keys=True))

    @property
    def key(self) -> str:
        blob = json.dumps({"kind": self.kind, "params": self.params, "scenario": self.scenario_json,
                           "version": __version__, "code": code_fingerprint()}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:20]

    @property
    def label(self) -> str:
        return self.kind + " " + " ".join(f"{k}={v}" for k, v in self.params)

    def param(self, name: str, default: Any = None) -> Any:
        return dict(self.params).get(name, default)


def run_case(case: Case) -> dict[str, Any]:
    """Compute one case (in a worker process). Returns the result's ``to_dict()``."""
    scenario = Scenario.from_dict(json.loads(case.scenario_json), name="reproduce")
    p = dict(case.params)
    if case.kind == "static":
        from ..static import solve_static

        return solve_static(scenario, mode=p["mode"], power_dbm=p["power_dbm"]).to_dict()
    if case.kind == "region":
        from ..static import altitude_region_map

        return altitude_region_map(scenario, mode=p["mode"], spacing_m=p["spacing_m"]).to_dict()
    if case.kind == "mobile":
        from ..mobile import solve_mobile

        bound_work = float(p.get("bound_work", 0.0))
        # the paper's algorithm: the AO from the fly-hover-fly start of Remark 1 (not the package's multistart)
        return solve_mobile(scenario, scheme=p["scheme"], mode=p["mode"], duration_s=p["duration_s"],
                            method=p.get("method", "reference"), init="fhf", bound=bound_work > 0,
                            bound_work_limit=bound_work if bound_work > 0 else None,
                            bound_tolerance=float(p.get("bound_tolerance", 0.01))).to_dict()
    raise ValueError(f"unknown case kind {case.kind!r}")


def _timed(runner: Callable[[Case], dict[str, Any]], case: Case) -> tuple[dict[str, Any], float]:
    t0 = time.perf_counter()
    result = runner(case)
    return result, time.perf_counter() - t0


class CaseCache:
    """Directory of finished cases, one JSON file per case key (written atomically).

    A file holds ``{"format": 2, "compute_time_s": ..., "result": {...}}``. ``read=False`` (``--no-cache``)
    ignores the existing files, so every case is recomputed and its file rewritten.
    """

    def __init__(self, directory: Path, *, read: bool = True):
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.read = read

    def path(self, case: Case) -> Path:
        return self.directory / f"{case.kind}-{case.key}.json"

    def entry(self, case: Case) -> dict[str, Any] | None:
        """The stored ``{"result", "compute_time_s"}`` of ``case``, or None (missing, damaged, old format)."""
        if not self.read:
            return None
        path = self.path(case)
        if not path.exists():
            return None
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None  # a damaged entry is recomputed
        if not isinstance(data, dict) or data.get("format") != CACHE_FORMAT or not isinstance(data.get("result"), dict):
            return None
        return data

    def get(self, case: Case) -> dict[str, Any] | None:
        data = self.entry(case)
        return None if data is None else data["result"]

    def put(self, case: Case, result: dict[str, Any], compute_time_s: float = 0.0) -> None:
        text = json.dumps({"format": CACHE_FORMAT, "compute_time_s": float(compute_time_s), "result": result},
                          allow_nan=False)
        atomic_write_text(self.path(case), text)


class CasesInterrupted(PicklableError, KeyboardInterrupt):
    """Ctrl-C during a reproduction: ``cached`` of ``total`` cases are in ``directory``; ``phase`` is what was
    running: ``"cases"`` (:func:`run_cases`), ``"figures"`` or ``"report"`` (drawn from the cache on a rerun)."""

    def __init__(self, cached: int, total: int, directory: Path, phase: str = "cases"):
        super().__init__(f"{cached} of {total} cases are cached in {directory}")
        self.cached, self.total, self.directory, self.phase = cached, total, Path(directory), phase


@dataclass
class RunStats:
    """What :func:`run_cases` did: cases read from the cache, computed now, and their compute times."""

    total: int = 0
    cached: int = 0
    computed: int = 0
    #: sum of the stored compute times of every case (cached ones included), s of worker time
    compute_time_s: float = 0.0
    #: the part of it spent in this run
    compute_time_this_run_s: float = 0.0
    #: stored compute time of each case (s)
    times: dict = field(default_factory=dict)
    #: the cases read from the cache
    hits: set = field(default_factory=set)
    #: the cases to compute in this run (known before the first of them finishes)
    pending: list = field(default_factory=list)


def predicted_seconds(case: Case) -> float:
    """Rough compute time of ``case`` (s of one worker): the progress ETA weighs the cases by it, since a certified
    bound costs about its budget and a static solve a fraction of a second (only the ratios matter)."""
    if case.kind == "mobile":
        from ..bounds import WORK_PER_SECOND

        return float(case.param("bound_work", 0.0) or 0.0) / WORK_PER_SECOND + \
            (0.05 if case.param("method") == "fast" else 1.0)
    if case.kind == "region":  # per cell of the 2 km map
        return (2000.0 / float(case.param("spacing_m", 5.0))) ** 2 * 8e-6
    return 0.25


def _worker_init(parent_pid: int, deathsig: bool, jobs: int = 1) -> None:
    """Pool initializer: Ctrl-C is handled by the parent alone (which terminates the workers), a worker
    exits when the parent dies, and the ``jobs`` workers share the cores' kernel threads."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    watch_parent(parent_pid, 0.5, deathsig)
    share_kernel_threads(jobs)


def run_cases(cases: Iterable[Case], cache: CaseCache, *, jobs: int = 1,
              progress: Callable[[Case, bool], None] | None = None,
              runner: Callable[[Case], dict[str, Any]] = run_case,
              stats: RunStats | None = None) -> dict[Case, dict[str, Any]]:
    """Run every case not already in ``cache``; returns results for all cases.

    ``progress(case, cached)`` is called once per finished case. Cases are submitted longest-first
    (mobile before static) so the pool stays busy; each finished case is stored at once. ``runner``
    computes one case (default :func:`run_case`; it must be picklable for ``jobs > 1``). ``stats`` (if
    given) is filled in.

    On Ctrl-C (KeyboardInterrupt) the queued cases are cancelled and the running ones terminated, so the
    call returns within seconds; it raises :class:`CasesInterrupted` saying how many cases are stored.
    """
    cases = list(dict.fromkeys(cases))
    stats = stats if stats is not None else RunStats()
    stats.total = len(cases)
    results: dict[Case, dict[str, Any]] = {}
    todo: list[Case] = []
    for case in cases:
        hit = cache.entry(case)
        if hit is not None:
            results[case] = hit["result"]
            stats.cached += 1
            stats.hits.add(case)
            stats.times[case] = float(hit.get("compute_time_s", 0.0))
            stats.compute_time_s += stats.times[case]
            if progress:
                progress(case, True)
        else:
            todo.append(case)
    order = {"mobile": 0, "region": 1, "static": 2}
    todo.sort(key=lambda c: (order.get(c.kind, 3), -float(c.param("duration_s", 0) or 0)))
    stats.pending = list(todo)

    def finish(case: Case, result: dict[str, Any], seconds: float) -> None:
        cache.put(case, result, seconds)
        results[case] = result
        stats.computed += 1
        stats.times[case] = seconds
        stats.compute_time_s += seconds
        stats.compute_time_this_run_s += seconds
        if progress:
            progress(case, False)

    if not todo:
        return results
    if jobs <= 1:
        try:
            for case in todo:
                checkpoint()
                finish(case, *_timed(runner, case))
        except KeyboardInterrupt as exc:
            raise CasesInterrupted(stats.cached + stats.computed, stats.total, cache.directory) from exc
        return results
    on_main_thread = threading.current_thread() is threading.main_thread()
    pool = ProcessPoolExecutor(max_workers=jobs, initializer=_worker_init,
                               initargs=(os.getpid(), on_main_thread, jobs))
    try:
        pending: dict[Future, Case] = {pool.submit(_timed, runner, c): c for c in todo}
        while pending:
            # wake up regularly so a Ctrl-C is handled at once, whichever thread the signal reached
            done, _ = wait(pending, timeout=0.25, return_when=FIRST_COMPLETED)
            checkpoint()
            for fut in done:
                case = pending.pop(fut)
                finish(case, *fut.result())
    except KeyboardInterrupt as exc:
        terminate_pool(pool)
        raise CasesInterrupted(stats.cached + stats.computed, stats.total, cache.directory) from exc
    except BaseException:
        terminate_pool(pool)
        raise
    pool.shutdown(wait=True)
    return results
