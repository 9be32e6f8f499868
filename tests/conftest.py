"""Shared test helpers."""

from __future__ import annotations

import os
import shutil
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


@pytest.fixture(scope="session")
def paper():
    from uav_secrecy import load_scenario

    return load_scenario("paper")
