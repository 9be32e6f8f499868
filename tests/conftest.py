"""Shared test helpers."""

from __future__ import annotations

import os
import shutil
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

ROOT = Path(__file__).resolve().parents[1]


def console_script() -> list[str]:
    """The real installed console script (falls back to ``python -m`` only if it is missing)."""
    exe = Path(sys.executable).with_name("uav-secrecy")
    if exe.exists():
        return [str(exe)]
    found = shutil.which("uav-secrecy")
    if found:
        return [found]
    return [sys.executable, "-m", "uav_secrecy.cli"]


def run_cli(*args: str, cwd: Path | None = None, timeout: float = 300) -> subprocess.CompletedProcess:
    env = dict(os.environ, MPLBACKEND="Agg")
    env.pop("UAV_SECRECY_DEBUG", None)
    return subprocess.run([*console_script(), *args], capture_output=True, text=True, cwd=cwd, timeout=timeout,
                          env=env)


def store_rows(path: Path) -> int:
    """Rows in a study store's ``cases`` table, read-only (0 while it does not exist or is locked)."""
    try:
        con = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=5)
        try:
            return int(con.execute("SELECT COUNT(*) FROM cases").fetchone()[0])
        finally:
            con.close()
    except sqlite3.Error:
        return 0


@pytest.fixture(scope="session")
def paper():
    from uav_secrecy import load_scenario

    return load_scenario("paper")
