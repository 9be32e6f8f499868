"""Ctrl-C is never lost and always says how to resume (issue #29 item 4).

Real SIGINTs to the process group of a real command, timed by events (progress lines on stderr, or the
code reaching a given step), never by sleeps alone: during the cases, during the figures, during the
reports of ``reproduce --quick``, and inside a destructor (where CPython swallows a KeyboardInterrupt).
"""

from __future__ import annotations

import json
import os
import queue
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from conftest import console_script

#: generous: the command exits well within a second here; a loaded machine may be slower
EXIT_LIMIT_S = 10.0


def _env(**extra: str) -> dict[str, str]:
    env = dict(os.environ, MPLBACKEND="Agg", UAV_SECRECY_PROGRESS_INTERVAL="0.1", **extra)
    env.pop("UAV_SECRECY_DEBUG", None)
    return env


def _default_sigint() -> None:  # a test run started as a background job would otherwise ignore SIGINT
    signal.signal(signal.SIGINT, signal.SIG_DFL)


class Run:
    """A command in its own process group whose stderr lines are collected as they come."""

    def __init__(self, args: list[str], env: dict[str, str]):
        self.proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                                     start_new_session=True, preexec_fn=_default_sigint)
        self.lines: queue.Queue[str] = queue.Queue()
        self.stderr: list[str] = []
        self.stdout = ""
        self.reader = threading.Thread(target=self._read, daemon=True)  # the only reader of stderr
        self.reader.start()

    def _read(self) -> None:
        for line in self.proc.stderr:
            self.stderr.append(line.rstrip("\n"))
            self.lines.put(line)

    def wait_for(self, pattern: str, timeout: float = 600) -> str | None:
        """The first stderr line matching ``pattern`` (None if the command ended or ``timeout`` passed)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=0.2)
            except queue.Empty:
                if self.proc.poll() is not None:
                    return None
                continue
            if re.search(pattern, line):
                return line
        return None

    def interrupt(self) -> tuple[int, float]:
        """SIGINT to the whole group (as a terminal's Ctrl-C); the exit status and the seconds until exit."""
        t0 = time.monotonic()
        os.killpg(self.proc.pid, signal.SIGINT)
        try:
            rc = self.proc.wait(timeout=120)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()
            return -9, 120.0
        exit_s = time.monotonic() - t0
        self.stdout = self.proc.stdout.read()  # a short summary: it fits in the pipe while the command runs
        return rc, exit_s

    def text(self) -> str:
        self.reader.join(30)  # every line up to the end of the stream
        return "\n".join(self.stderr)


def _cached(cache: Path) -> int:
    return sum(1 for p in cache.glob("*.json") if not p.name.startswith(".")) if cache.is_dir() else 0


def _check_stopped(run: Run, rc: int, exit_s: float, out: Path, where: str) -> str:
    err = run.text()
    assert rc == 130, (rc, err[-2000:])
    assert exit_s < EXIT_LIMIT_S, (exit_s, err[-2000:])
    assert "Traceback" not in err and "Exception ignored" not in err, err[-3000:]
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert lines[-1] == "error: interrupted", lines[-3:]
    m = re.fullmatch(rf"interrupted{where}: (\d+) of (\d+) cases are cached in (.+); rerun the same command to "
                     r"resume(?: \(the figures and reports are drawn again from the cache\))?", lines[-2])
    assert m, err[-3000:]
    assert int(m.group(1)) == _cached(out / "cache") and m.group(3) == str(out / "cache"), (m.groups(), err)
    assert not list(out.rglob(".*.tmp")), list(out.rglob(".*.tmp"))  # no half-written file
    for png in out.rglob("*.png"):
        assert png.read_bytes().endswith(b"IEND\xaeB`\x82"), png
    return lines[-2]


def test_ctrl_c_at_several_points_of_reproduce(tmp_path):
    out = tmp_path / "repro"
    args = [*console_script(), "reproduce", "--quick", "--out", str(out), "--jobs", "2"]
    # 1. while the cases run
    run = Run(args, _env())
    assert run.wait_for(r"^reproducing: ([3-9]|\d\d)/\d+ cases"), run.text()
    rc, exit_s = run.interrupt()
    line = _check_stopped(run, rc, exit_s, out, r"(?: while drawing the figures)?")
    print(f"cases: exit {exit_s:.2f} s after SIGINT: {line}")
    # 2. while the figures are drawn (the rerun finishes the cases first)
    run = Run(args, _env())
    assert run.wait_for(r"^drawing figures and reports: ([2-9]|\d\d)/\d+ steps"), run.text()
    rc, exit_s = run.interrupt()
    line = _check_stopped(run, rc, exit_s, out, " while drawing the figures")
    print(f"figures: exit {exit_s:.2f} s after SIGINT: {line}")
    total = int(re.search(r"of (\d+) cases", line).group(1))
    assert _cached(out / "cache") == total
    # 3. while the reports are written: the SIGINT is sent when the code reaches the first report
    script = ("import os, signal, sys, time\n"
              "from uav_secrecy import cli\n"
              "import uav_secrecy.experiments.reproduce\n"
              "r = sys.modules['uav_secrecy.experiments.reproduce']\n"
              "write = r._write_reports\n"
              "def interrupted_write(*a):\n"
              "    os.killpg(os.getpgrp(), signal.SIGINT)\n"
              "    t = time.monotonic()\n"
              "    while time.monotonic() - t < 30: pass\n"
              "    return write(*a)\n"
              "r._write_reports = interrupted_write\n"
              "sys.exit(cli.main(sys.argv[1:]))\n")
    run = Run([sys.executable, "-c", script, *args[len(console_script()):]], _env())
    t0 = time.monotonic()
    run.proc.wait(timeout=600)
    run.stdout = run.proc.stdout.read()  # (the summary of an interrupted run is empty)
    line = _check_stopped(run, run.proc.returncode, 0.0, out, " while writing the reports")
    print(f"reports: {line} ({time.monotonic() - t0:.1f} s in all)")
    # 4. a rerun completes from the cache
    res = subprocess.run([*args, "--json"], capture_output=True, text=True, env=_env(), timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    summary = json.loads(res.stdout)
    assert summary["cases_cached"] == summary["cases"] == total


SWALLOWED = """
import os, signal, sys, time
from uav_secrecy import cli

class Finaliser:
    def __del__(self):  # Ctrl-C arrives while a destructor runs: CPython cannot raise it there
        os.kill(os.getpid(), signal.SIGINT)
        t = time.monotonic()
        while time.monotonic() - t < 0.5:
            pass

@cli.app.command("busy")
def busy():
    Finaliser()
    t = time.monotonic()
    while time.monotonic() - t < 30:
        pass
    print("ran on after the Ctrl-C", flush=True)

sys.exit(cli.main(["busy"]))
"""


def test_ctrl_c_inside_a_destructor_is_not_lost():
    """A KeyboardInterrupt raised in a destructor or a weakref callback is only printed ("Exception ignored")
    by CPython; the reproduction then ran on and exited 0. Inside the CLI it stops the command."""
    t0 = time.monotonic()
    res = subprocess.run([sys.executable, "-c", SWALLOWED], capture_output=True, text=True, env=_env(), timeout=120,
                         preexec_fn=_default_sigint)
    took = time.monotonic() - t0
    assert res.returncode == 130, (res.returncode, res.stdout, res.stderr)
    assert "ran on" not in res.stdout and "Exception ignored" not in res.stderr, res.stderr
    assert res.stderr.strip() == "error: interrupted" and took < 25, (took, res.stderr)


STUCK_THREAD = """
import threading, time
from uav_secrecy import cli
# a worker pool's thread that never ends (its killed workers left its queue's feeder blocked)
threading.Thread(target=threading.Event().wait, name="stuck-pool-thread").start()
cli._exit(130, None)
"""


def test_ctrl_c_exit_does_not_wait_for_a_stuck_pool_thread():
    """After "error: interrupted" the interpreter's exit joins every non-daemon thread without a time limit; a pool
    thread that never ends kept the process alive (seen once in CI: killed 120 s after Ctrl-C)."""
    t0 = time.monotonic()
    res = subprocess.run([sys.executable, "-c", STUCK_THREAD], capture_output=True, text=True, env=_env(), timeout=60)
    assert res.returncode == 130, (res.returncode, res.stderr)
    assert time.monotonic() - t0 < 20
