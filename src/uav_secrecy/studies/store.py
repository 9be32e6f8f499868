"""SQLite result store for studies: one row per case, committed as soon as the case finishes.

Schema (version :data:`SCHEMA_VERSION`)
---------------------------------------
``meta(key, value)``
    ``schema_version``, ``created_at``, ``created_by`` (package version).
``studies(name, spec_json, source, num_cases, created_at, updated_at)``
    One row per study name (the latest spec run under that name).
``study_cases(study, case_key, ordinal, topology, receivers, eavesdroppers, params_json, scheme, mode, method)``
    Which cases belong to a study and their labels (topology index, K, J, grid values).
    Replaced as a whole when a study is (re)started, in one transaction.
``cases(case_key UNIQUE, ...)``
    The content-addressed results: full scenario JSON, scheme, mode, method, ``status`` (``ok`` |
    ``failed``), ``error`` / ``error_type``, solver status/message/iterations/converged, rates,
    upper bound and gap, duration and slots, solver and case wall times, worker, timestamps,
    package version, the full result JSON (without arrays) and the arrays ``trajectory_m`` (N, 3),
    ``power_w`` (N,) and ``secrecy_rate_bps_hz`` (N,) as ``.npy`` blobs (exact float64).

The database runs in WAL mode with ``synchronous=FULL``; each case is one transaction (``INSERT OR
IGNORE`` on the UNIQUE key, ``INSERT OR REPLACE`` when retrying failures), so a process killed at
any point (even ``kill -9``) loses at most the cases that had not finished, and a rerun neither
duplicates nor loses a case.
"""

from __future__ import annotations

import io
import json
import sqlite3
import time
from pathlib import Path
from typing import Any, Iterable, Iterator, Mapping

import numpy as np

from .. import __version__
from ..scenario import ScenarioError

__all__ = ["ARRAY_COLUMNS", "SCHEMA_VERSION", "Store", "decode_array", "encode_array"]

SCHEMA_VERSION = 1
ARRAY_COLUMNS = ("trajectory_m", "power_w", "secrecy_rate_bps_hz")

_SCALAR_COLUMNS: tuple[tuple[str, str], ...] = (
    ("scheme", "TEXT NOT NULL"),
    ("mode", "TEXT NOT NULL"),
    ("method", "TEXT NOT NULL"),
    ("solver", "TEXT"),
    ("solver_options_json", "TEXT"),
    ("scenario_json", "TEXT NOT NULL"),
    ("status", "TEXT NOT NULL"),            # ok | failed
    ("error_type", "TEXT"),
    ("error", "TEXT"),
    ("solver_status", ""),              # as the solver reports it (int or text)
    ("message", "TEXT"),
    ("converged", "INTEGER"),
    ("iterations", "INTEGER"),
    ("average_secrecy_rate_bps_hz", "REAL"),
    ("upper_bound_bps_hz", "REAL"),
    ("gap", "REAL"),
    ("duration_s", "REAL"),
    ("slots", "INTEGER"),
    ("wall_time_s", "REAL"),                # solver-reported time
    ("case_time_s", "REAL"),                # wall time of the whole case in the worker
    ("worker", "TEXT"),
    ("started_at", "REAL"),
    ("finished_at", "REAL"),
    ("package_version", "TEXT"),
    ("result_json", "TEXT"),
)
CASE_COLUMNS: tuple[str, ...] = ("case_key",) + tuple(c for c, _ in _SCALAR_COLUMNS) + ARRAY_COLUMNS

_DDL = [
    "CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT)",
    "CREATE TABLE IF NOT EXISTS studies (name TEXT PRIMARY KEY, spec_json TEXT NOT NULL, source TEXT, "
    "num_cases INTEGER, created_at REAL, updated_at REAL)",
    "CREATE TABLE IF NOT EXISTS study_cases (study TEXT NOT NULL, case_key TEXT NOT NULL, ordinal INTEGER, "
    "topology INTEGER, receivers INTEGER, eavesdroppers INTEGER, params_json TEXT, scheme TEXT, mode TEXT, "
    "method TEXT, PRIMARY KEY (study, case_key))",
    "CREATE TABLE IF NOT EXISTS cases (case_key TEXT NOT NULL UNIQUE, "
    + ", ".join(f"{c} {t}".strip() for c, t in _SCALAR_COLUMNS) + ", "
    + ", ".join(f"{c} BLOB" for c in ARRAY_COLUMNS) + ")",
    "CREATE INDEX IF NOT EXISTS study_cases_key ON study_cases (case_key)",
]


def encode_array(value: Any) -> bytes | None:
    """A numpy array as ``.npy`` bytes (None stays None)."""
    if value is None:
        return None
    buf = io.BytesIO()
    np.save(buf, np.asarray(value, dtype=float), allow_pickle=False)
    return buf.getvalue()


def decode_array(blob: bytes | None) -> np.ndarray | None:
    if blob is None:
        return None
    return np.load(io.BytesIO(blob), allow_pickle=False)


class Store:
    """A study result database (SQLite file). Use as a context manager or call :meth:`close`.

    ``Store(path, create=False)`` opens an existing store only (for export/plot) and raises
    :class:`ScenarioError` when the file is missing or is not a study store. ``key`` names the
    store in those errors as the user gave it (``--store`` for ``sweep``, the positional ``STORE``
    argument for ``export`` and ``plot-study``).
    """

    def __init__(self, path: str | Path, *, create: bool = True, key: str = "--store"):
        self.path = Path(path)
        self.key = key
        if not create and not self.path.exists():
            raise ScenarioError(self.key, f"store '{self.path}' does not exist; run `uav-secrecy sweep SPEC --store "
                                           f"{self.path}` first")
        if self.path.is_dir():
            raise ScenarioError(self.key, f"'{self.path}' is a directory; give a database file such as study.sqlite")
        if create and not self.path.parent.exists():
            raise ScenarioError(self.key, f"directory '{self.path.parent}' does not exist; create it first")
        try:
            self.conn = sqlite3.connect(str(self.path), timeout=60.0, isolation_level=None)
            self.conn.execute("PRAGMA busy_timeout = 60000")
            self.conn.execute("PRAGMA journal_mode = WAL")
            self.conn.execute("PRAGMA synchronous = FULL")
            self._init_schema(create)
        except sqlite3.DatabaseError as exc:
            raise ScenarioError(self.key, f"'{self.path}' is not a usable SQLite study store ({exc}); "
                                           "choose another file") from None

    # -- schema --------------------------------------------------------------- #
    def _init_schema(self, create: bool) -> None:
        tables = {r[0] for r in self.conn.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        if "meta" in tables:
            row = self.conn.execute("SELECT value FROM meta WHERE key='schema_version'").fetchone()
            version = int(row[0]) if row else 0
            if version != SCHEMA_VERSION:
                raise ScenarioError(self.key, f"'{self.path}' has store schema version {version}, this package "
                                               f"reads version {SCHEMA_VERSION}; use a new store file")
            return
        if tables and "cases" not in tables:
            raise ScenarioError(self.key, f"'{self.path}' is an SQLite database but not a study store; "
                                           "choose another file")
        if not create:
            raise ScenarioError(self.key, f"'{self.path}' is not a study store; run a sweep into it first")
        with self.transaction():
            for stmt in _DDL:
                self.conn.execute(stmt)
            self.conn.executemany("INSERT OR IGNORE INTO meta (key, value) VALUES (?, ?)",
                                  [("schema_version", str(SCHEMA_VERSION)), ("created_at", repr(time.time())),
                                   ("created_by", __version__)])

    def transaction(self) -> "_Txn":
        return _Txn(self.conn)

    def close(self) -> None:
        self.conn.close()

    def __enter__(self) -> "Store":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- studies -------------------------------------------------------------- #
    def register_study(self, name: str, spec_dict: Mapping[str, Any], cases: Iterable[Any],
                       source: str | None = None) -> None:
        """Record the study and (re)place its case membership, in one transaction."""
        cases = list(cases)
        now = time.time()
        rows = [(name, c.key, c.ordinal, c.topology, c.receivers, c.eavesdroppers,
                 json.dumps(dict(c.params), sort_keys=True), c.scheme, c.mode, c.method) for c in cases]
        with self.transaction():
            old = self.conn.execute("SELECT created_at FROM studies WHERE name=?", (name,)).fetchone()
            self.conn.execute("INSERT OR REPLACE INTO studies (name, spec_json, source, num_cases, created_at, "
                              "updated_at) VALUES (?, ?, ?, ?, ?, ?)",
                              (name, json.dumps(spec_dict, sort_keys=True), source, len(cases),
                               old[0] if old else now, now))
            self.conn.execute("DELETE FROM study_cases WHERE study=?", (name,))
            self.conn.executemany("INSERT OR IGNORE INTO study_cases VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)", rows)

    def studies(self) -> list[dict[str, Any]]:
        rows = self.conn.execute("SELECT name, spec_json, source, num_cases, created_at, updated_at FROM studies "
                                 "ORDER BY updated_at").fetchall()
        return [{"name": r[0], "spec": json.loads(r[1]), "source": r[2], "num_cases": r[3], "created_at": r[4],
                 "updated_at": r[5]} for r in rows]

    def resolve_study(self, name: str | None) -> str | None:
        """``name`` checked to exist; None -> the only study, or None (all cases) when several exist."""
        names = [s["name"] for s in self.studies()]
        if name is None:
            return names[0] if len(names) == 1 else None
        if name not in names:
            raise ScenarioError("--study", f"no study '{name}' in '{self.path}'; studies: {', '.join(names) or 'none'}")
        return name

    # -- cases ---------------------------------------------------------------- #
    def finished_keys(self, *, include_failed: bool = True) -> set[str]:
        sql = "SELECT case_key FROM cases" + ("" if include_failed else " WHERE status='ok'")
        return {r[0] for r in self.conn.execute(sql)}

    def put(self, record: Mapping[str, Any], *, replace: bool = False) -> bool:
        """Insert one finished case (one transaction). Returns False if the key was already stored."""
        values = []
        for col in CASE_COLUMNS:
            v = record.get(col)
            if col in ARRAY_COLUMNS:
                v = encode_array(v)
            elif isinstance(v, (dict, list, tuple)) and col.endswith("_json"):
                v = json.dumps(v, sort_keys=True, allow_nan=False)
            elif isinstance(v, (np.floating, np.integer, np.bool_)):
                v = v.item()
            if isinstance(v, bool):
                v = int(v)
            if isinstance(v, float) and not np.isfinite(v):
                v = None
            values.append(v)
        verb = "INSERT OR REPLACE" if replace else "INSERT OR IGNORE"
        sql = f"{verb} INTO cases ({', '.join(CASE_COLUMNS)}) VALUES ({', '.join('?' * len(CASE_COLUMNS))})"
        with self.transaction():
            cur = self.conn.execute(sql, values)
        return cur.rowcount > 0

    def count(self, study: str | None = None) -> dict[str, int]:
        if study is None:
            rows = self.conn.execute("SELECT status, COUNT(*) FROM cases GROUP BY status").fetchall()
        else:
            rows = self.conn.execute("SELECT c.status, COUNT(*) FROM study_cases s JOIN cases c USING (case_key) "
                                     "WHERE s.study=? GROUP BY c.status", (study,)).fetchall()
        return {r[0]: int(r[1]) for r in rows}

    def rows(self, study: str | None = None, *, arrays: bool = False) -> Iterator[dict[str, Any]]:
        """Finished cases joined with their study labels (``study``, ``topology``, ``receivers``,
        ``eavesdroppers``, ``params`` dict). Without a study, every study's rows (cases that belong to
        no study appear once with ``study`` None)."""
        cols = [c for c in CASE_COLUMNS if arrays or c not in ARRAY_COLUMNS]
        sel = ", ".join(f"c.{c}" for c in cols)
        labels = "s.study, s.ordinal, s.topology, s.receivers, s.eavesdroppers, s.params_json"
        if study is not None:
            sql = (f"SELECT {labels}, {sel} FROM study_cases s JOIN cases c USING (case_key) WHERE s.study=? "
                   "ORDER BY s.ordinal")
            cur = self.conn.execute(sql, (study,))
        else:
            sql = (f"SELECT {labels}, {sel} FROM cases c LEFT JOIN study_cases s USING (case_key) "
                   "ORDER BY s.study, s.ordinal, c.finished_at")
            cur = self.conn.execute(sql)
        for r in cur:
            d = dict(zip(["study", "ordinal", "topology", "receivers", "eavesdroppers", "params_json"] + cols, r))
            d["params"] = json.loads(d.pop("params_json") or "{}")
            for c in ARRAY_COLUMNS:
                if c in d:
                    d[c] = decode_array(d[c])
            yield d


class _Txn:
    """``BEGIN IMMEDIATE`` ... ``COMMIT`` (``ROLLBACK`` on error) on an autocommit connection."""

    def __init__(self, conn: sqlite3.Connection):
        self.conn = conn

    def __enter__(self):
        self.conn.execute("BEGIN IMMEDIATE")
        return self.conn

    def __exit__(self, exc_type, *_):
        self.conn.execute("ROLLBACK" if exc_type else "COMMIT")
        return False
