"""Independent computation cases behind the paper's figures, with a content-addressed cache.

A :class:`Case` is a small, hashable description (kind + parameters + scenario). Running it gives a
plain JSON-able dict. Cases run in a process pool; each finished case is written to
``<out>/cache/<key>.json`` atomically, so a second run that changes nothing only reads files and an
interrupted run keeps everything that finished.
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import tempfile
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

from .. import __version__
from ..scenario import Scenario

__all__ = ["Case", "CaseCache", "run_case", "run_cases"]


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
                           "version": __version__}, sort_keys=True)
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
        return solve_mobile(scenario, scheme=p["scheme"], mode=p["mode"], duration_s=p["duration_s"],
                            method=p.get("method", "reference"), bound=bound_work > 0,
                            bound_work_limit=bound_work if bound_work > 0 else None).to_dict()
    raise ValueError(f"unknown case kind {case.kind!r}")


class CaseCache:
    """Directory of finished cases, one JSON file per case key (written atomically)."""

    def __init__(self, directory: Path):
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)

    def path(self, case: Case) -> Path:
        return self.directory / f"{case.kind}-{case.key}.json"

    def get(self, case: Case) -> dict[str, Any] | None:
        path = self.path(case)
        if not path.exists():
            return None
        try:
            return json.loads(path.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError):
            return None  # a damaged entry is recomputed

    def put(self, case: Case, result: dict[str, Any]) -> None:
        path = self.path(case)
        fd, tmp = tempfile.mkstemp(dir=self.directory, prefix=".tmp-", suffix=".json")
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            json.dump(result, fh, allow_nan=False)
        os.replace(tmp, path)


def _ignore_sigint() -> None:
    """Pool initializer: Ctrl-C is handled by the parent alone, which cancels the pending cases."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def run_cases(cases: Iterable[Case], cache: CaseCache, *, jobs: int = 1,
              progress: Callable[[Case, bool], None] | None = None) -> dict[Case, dict[str, Any]]:
    """Run every case not already in ``cache``; returns results for all cases.

    ``progress(case, cached)`` is called once per finished case. Cases are submitted longest-first
    (mobile before static) so the pool stays busy. On KeyboardInterrupt the pool is cancelled; all
    finished cases are already in the cache.
    """
    cases = list(dict.fromkeys(cases))
    results: dict[Case, dict[str, Any]] = {}
    todo: list[Case] = []
    for case in cases:
        hit = cache.get(case)
        if hit is not None:
            results[case] = hit
            if progress:
                progress(case, True)
        else:
            todo.append(case)
    order = {"mobile": 0, "region": 1, "static": 2}
    todo.sort(key=lambda c: (order.get(c.kind, 3), -float(c.param("duration_s", 0) or 0)))
    if not todo:
        return results
    if jobs <= 1:
        for case in todo:
            results[case] = run_case(case)
            cache.put(case, results[case])
            if progress:
                progress(case, False)
        return results
    pool = ProcessPoolExecutor(max_workers=jobs, initializer=_ignore_sigint)
    try:
        pending: dict[Future, Case] = {pool.submit(run_case, c): c for c in todo}
        while pending:
            # wake up regularly so a Ctrl-C is handled at once, whichever thread the signal reached
            done, _ = wait(pending, timeout=0.25, return_when=FIRST_COMPLETED)
            for fut in done:
                case = pending.pop(fut)
                results[case] = fut.result()
                cache.put(case, results[case])
                if progress:
                    progress(case, False)
    except BaseException:
        # pending cases are dropped; the ones already running finish (at most one case per worker)
        # before the interpreter exits -- terminating them can deadlock the executor's manager thread
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)
    return results
