"""The shared progress reporter: plain lines on stderr when it is not a terminal.

``sweep`` (and ``reproduce``) used to print nothing for minutes under CI / nohup / a log file: the rich
bar is invisible there. Now a plain ``label: done/total cases, rate, elapsed, ETA`` line appears at most
every ``interval_s`` seconds, plus a final line.
"""

from __future__ import annotations

import io
import re
import subprocess
import sys
import threading
import time

import pytest

from test_studies import sub_env, write_spec

from uav_secrecy.progress import ProgressReporter, format_duration, plain_line

LINE = re.compile(r"^(?P<label>[\w-]+): (?P<done>\d+)/(?P<total>\d+) cases, (?:[\d.]+ cases/(?:s|min)|-- cases/s), "
                  r"(?:\d+ (?:s|min|h)[\w ]*? elapsed(?:, ETA .+)?|(?:done in|stopped after) .+)$")


class FakeClock:
    def __init__(self):
        self.t = 1000.0
        self.lock = threading.Lock()

    def __call__(self) -> float:
        with self.lock:
            return self.t

    def step(self, dt: float) -> None:
        with self.lock:
            self.t += dt


def test_plain_line_format():
    assert plain_line("sweep", 12, 40, 30.0, 0.4) == "sweep: 12/40 cases, 0.40 cases/s, 30 s elapsed, ETA 1 min 10 s"
    assert plain_line("sweep", 0, 40, 3.0, None) == "sweep: 0/40 cases, -- cases/s, 3 s elapsed, ETA --"
    assert plain_line("sweep", 40, 40, 3725.0, 0.01, final="done in") == \
        "sweep: 40/40 cases, 0.60 cases/min, done in 1 h 02 min"
    assert format_duration(59.4) == "59 s" and format_duration(65) == "1 min 05 s"


def test_plain_lines_are_rate_limited_and_end_with_a_final_line():
    clock, buf = FakeClock(), io.StringIO()
    with ProgressReporter("sweep", stream=buf, terminal=False, interval_s=5.0, heartbeat_s=1e9,
                          clock=clock) as advance:
        advance(0, 100)
        for i in range(1, 101):  # 100 cases over 20 s (fake time)
            clock.step(0.2)
            advance(i, 100, f"case {i}")
    lines = buf.getvalue().splitlines()
    assert all(LINE.match(ln) for ln in lines), lines
    # the first finished case prints at once, then at most one line per 5 s: <= 1 + 20 / 5, plus the final line
    assert 2 <= len(lines) <= 6, lines
    assert lines[0].startswith("sweep: 1/100 cases")
    assert lines[-1].startswith("sweep: 100/100 cases, 5.00 cases/s, done in 20 s"), lines[-1]
    mid = [ln for ln in lines[1:-1]]
    assert all("ETA" in ln and "elapsed" in ln for ln in mid), mid


def test_interrupted_run_says_stopped():
    clock, buf = FakeClock(), io.StringIO()
    with pytest.raises(KeyboardInterrupt):
        with ProgressReporter("sweep", stream=buf, terminal=False, heartbeat_s=1e9, clock=clock) as advance:
            advance(0, 10)
            clock.step(4.0)
            advance(3, 10)
            raise KeyboardInterrupt
    assert buf.getvalue().splitlines()[-1] == "sweep: 3/10 cases, 0.75 cases/s, stopped after 4 s"


def test_disabled_writes_nothing():
    buf = io.StringIO()
    with ProgressReporter("sweep", enabled=False, stream=buf, terminal=False) as advance:
        advance(0, 3)
        advance(3, 3)
    assert buf.getvalue() == ""


def test_heartbeat_when_nothing_finishes():
    """A long first case still shows the run is alive (a line per heartbeat, no finished case needed)."""
    buf = io.StringIO()
    with ProgressReporter("sweep", stream=buf, terminal=False, interval_s=0.05, heartbeat_s=0.1) as advance:
        advance(0, 7)
        deadline = time.monotonic() + 30
        while "sweep: 0/7 cases" not in buf.getvalue() and time.monotonic() < deadline:
            time.sleep(0.02)
    first = buf.getvalue().splitlines()[0]
    assert first.startswith("sweep: 0/7 cases, -- cases/s, ") and "ETA --" in first, first


def test_reproduce_progress_bar_alias_prints_plain_lines(capsys):
    """``reproduce`` keeps calling ``with _progress_bar(...) as advance: advance(done, total, label)``."""
    from uav_secrecy.cli import _progress_bar

    with _progress_bar("reproducing", enabled=True) as advance:  # capsys: stderr is not a terminal
        advance(1, 2, "fig 2")
        advance(2, 2, "fig 3")
    lines = capsys.readouterr().err.splitlines()
    assert lines[0].startswith("reproducing: 1/2 cases") and lines[-1].startswith("reproducing: 2/2 cases"), lines
    assert "done in" in lines[-1]
    with _progress_bar("reproducing", enabled=False) as advance:
        advance(1, 1, "x")
    assert capsys.readouterr().err == ""


def test_terminal_draws_the_rich_bar():
    buf = io.StringIO()
    with ProgressReporter("sweep", stream=buf, terminal=True) as advance:
        advance(0, 4)
        advance(4, 4, "proposed/colluding")
    out = buf.getvalue()
    assert "sweep" in out and "4/4" in out and not LINE.search(out.splitlines()[-1] if out else "")


@pytest.mark.parametrize("as_json", [False, True])
def test_sweep_with_stderr_on_a_pipe_prints_plain_progress_lines(tmp_path, as_json):
    spec = write_spec(tmp_path, powers="20.0", count=2)  # 8 cases
    db = tmp_path / "p.sqlite"
    cmd = [sys.executable, "-m", "uav_secrecy.studies.cli", "sweep", str(spec), "--store", str(db), "--jobs", "1"]
    res = subprocess.run(cmd + (["--json"] if as_json else []), capture_output=True, text=True, timeout=120,
                         env=sub_env(UAV_FAKE_DELAY="0.05", UAV_SECRECY_PROGRESS_INTERVAL="0.2"))
    assert res.returncode == 0, res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.startswith("sweep: ")]
    if as_json:
        assert lines == [] and res.stderr == ""
        return
    assert all(LINE.match(ln) for ln in lines), lines
    assert lines[0].startswith("sweep: 1/8 cases"), lines  # the first finished case shows at once
    assert lines[-1].startswith("sweep: 8/8 cases") and "done in" in lines[-1], lines
    assert "\x1b[" not in res.stderr  # no terminal control codes in a log


def test_eta_comes_from_the_remaining_work():
    """Issue #29 item 8: cases of very different cost (a certified bound against a static solve) made the ETA
    swing from 11 min to 3 min to 6 min; with the work of each item the ETA is that of the remaining work."""
    clock, buf = FakeClock(), io.StringIO()
    with ProgressReporter("reproducing", stream=buf, terminal=False, interval_s=0.0, heartbeat_s=1e9,
                          clock=clock) as advance:
        clock.step(8.0)
        advance(2, 10, "mobile", work=(80.0, 100.0))  # the two slow cases first: 80 % of the work in 8 s
    first = buf.getvalue().splitlines()[0]
    assert first == "reproducing: 2/10 cases, -- cases/s, 8 s elapsed, ETA 2 s", first  # not 32 s


def test_phases_end_with_their_own_final_line():
    clock, buf = FakeClock(), io.StringIO()
    with ProgressReporter("reproducing", stream=buf, terminal=False, interval_s=0.0, heartbeat_s=1e9,
                          clock=clock) as advance:
        clock.step(2.0)
        advance(4, 4, "static")
        advance.start_phase("drawing figures and reports", unit="steps")
        clock.step(3.0)
        advance(1, 3, "fig2a", work=(2.0, 4.0))
        clock.step(3.0)
        advance(3, 3, "report", work=(4.0, 4.0))
    lines = buf.getvalue().splitlines()
    assert lines[0].startswith("reproducing: 4/4 cases") and "done in 2 s" in lines[1], lines
    assert lines[2] == "drawing figures and reports: 1/3 steps, -- steps/s, 3 s elapsed, ETA 3 s", lines
    assert lines[-1].startswith("drawing figures and reports: 3/3 steps") and "done in 6 s" in lines[-1], lines


def test_the_certificate_shows_a_progress_bar_in_a_terminal():
    """Issue #29 item 8: the default `uav-secrecy mobile paper` spent almost all its time in the certificate with
    no progress shown. On a terminal a bar now follows it; in a pipe nothing is added to stderr."""
    import os
    import pty

    from conftest import console_script

    args = [*console_script(), "mobile", "paper", "--duration", "41", "--work-limit", "3e8"]
    env = dict(os.environ, MPLBACKEND="Agg", COLUMNS="120")
    pid, fd = pty.fork()
    if pid == 0:  # the child: stdout and stderr are the terminal
        os.execvpe(args[0], args, env)
    chunks = []
    while True:
        try:
            data = os.read(fd, 65536)
        except OSError:  # EIO: the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    _, status = os.waitpid(pid, 0)
    out = b"".join(chunks).decode("utf-8", "replace")
    assert os.waitstatus_to_exitcode(status) == 0, out
    assert "certifying" in out and "certified gap" in out and "100/100" in out, out
    assert "certified within" in out
    piped = subprocess.run(args, capture_output=True, text=True, env=env, timeout=300)
    assert piped.returncode == 0 and piped.stderr == "", piped.stderr


def test_make_demo_announces_each_set_up_step(tmp_path):
    """Issue #29 item 8: `make demo` on a fresh clone was silent for minutes (the environment, then the kernel
    build). Each set-up step now prints a line first (checked on make's dry run of a fresh environment)."""
    import shutil

    from conftest import ROOT

    if shutil.which("make") is None:
        pytest.skip("make is not installed")
    venv = tmp_path / "fresh-venv"
    res = subprocess.run(["make", "-n", "demo", f"VENV={venv}"], cwd=ROOT, capture_output=True, text=True,
                         timeout=60)
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    steps = [(i, ln) for i, ln in enumerate(lines) if ln.startswith('echo "make: ')]
    assert [ln.split("]")[0] for _, ln in steps[:3]] == ['echo "make: [1/3', 'echo "make: [2/3', 'echo "make: [3/3']
    for (i, _), command in zip(steps, ("-m venv", "pip install", "uav_secrecy.aot", "reproduce")):
        assert command in lines[i + 1], (lines[i], lines[i + 1])  # each line comes right before its step
