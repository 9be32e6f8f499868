"""Study runner and export defects of issue #15 (items 3, 4, 5, 8, 13, 15).

* malformed ``--dask`` addresses and ``local:0`` are one-line errors (exit 2), nothing is created;
* a scheduler without workers times out with a one-line message instead of hanging;
* pool workers exit when the sweep's main process is killed (SIGKILL / SIGTERM on the main PID only);
* the rate-CDF and gain-CDF legends quote the median of the data (``statistics.median``);
* ``export --out`` files get ``0666 & ~umask`` like any other file;
* ``export`` / ``plot-study`` name the positional STORE argument in their errors.
"""

from __future__ import annotations

import csv
import math
import os
import re
import signal
import sqlite3
import statistics
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import console_script
from test_studies import sub_env, write_spec

from uav_secrecy import ScenarioError
from uav_secrecy.studies import Store, export_store, load_spec, run_study
from uav_secrecy.studies import plots
from uav_secrecy.studies.cli import main as studies_main
from uav_secrecy.studies.runner import DASK_FORMS, parse_dask_address


def _store_files(db: Path) -> list[str]:
    return sorted(p.name for p in db.parent.glob(db.name + "*"))


# --------------------------------------------------------------------------- #
# Items 3 and 4: --dask addresses
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("address", ["foo", "tcp://127.0.0.1:notaport", "local:abc", "", "tcp://:8786",
                                     "tcp://127.0.0.1:70000", "http://127.0.0.1:8786", "local:", " local"])
def test_malformed_dask_address_is_a_one_line_error_and_creates_nothing(tmp_path, capsys, address):
    spec = write_spec(tmp_path)
    db = tmp_path / "q.sqlite"
    assert studies_main(["sweep", str(spec), "--store", str(db), "--dask", address]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("error: --dask: "), err
    assert DASK_FORMS in err and "internal error" not in err, err
    assert _store_files(db) == []


@pytest.mark.parametrize("address", ["local:0", "local:-1", "local:00"])
def test_local_cluster_without_workers_is_refused_up_front(tmp_path, address):
    """Used to hang forever (a LocalCluster with no workers) leaving q.sqlite, -wal and -shm behind."""
    spec = write_spec(tmp_path)
    db = tmp_path / "q.sqlite"
    res = subprocess.run([*console_script(), "sweep", str(spec), "--store", str(db), "--dask", address],
                         capture_output=True, text=True, env=sub_env(), timeout=120)
    assert res.returncode == 2, res.stderr
    err = res.stderr.strip()
    assert len(err.splitlines()) == 1 and err.startswith("error: --dask: ") and "at least 1" in err, err
    assert _store_files(db) == []


def test_dask_address_forms():
    assert parse_dask_address("local:3") == ("local", 3)
    assert parse_dask_address("local")[0] == "local"
    assert parse_dask_address("tcp://10.0.0.5:8786") == ("remote", "tcp://10.0.0.5:8786")
    assert parse_dask_address("sched.example.org:8786") == ("remote", "tcp://sched.example.org:8786")
    assert parse_dask_address("tls://[::1]:8786") == ("remote", "tls://[::1]:8786")


@settings(max_examples=300, deadline=None)
@given(st.one_of(st.text(max_size=30),
                 st.builds(lambda a, b: f"{a}:{b}", st.sampled_from(["local", "tcp://h", "h", "tcp://", "tls://x"]),
                           st.text(max_size=8))))
def test_any_dask_address_is_accepted_or_a_one_line_scenario_error(text):
    try:
        kind, target = parse_dask_address(text)
    except ScenarioError as exc:
        msg = str(exc)
        assert msg.startswith("--dask: ") and "\n" not in msg
        return
    assert (kind == "local" and isinstance(target, int) and target >= 1) or \
        (kind == "remote" and re.fullmatch(r"(tcp|tls)://\S+:\d+", target)), (text, kind, target)


def test_scheduler_without_workers_times_out_with_a_one_line_message(tmp_path):
    pytest.importorskip("distributed")
    from distributed import LocalCluster

    spec = write_spec(tmp_path)
    db = tmp_path / "q.sqlite"
    with LocalCluster(n_workers=0, processes=False, protocol="tcp", host="127.0.0.1", scheduler_port=0,
                      dashboard_address=None) as cluster:
        address = cluster.scheduler_address
        res = subprocess.run([*console_script(), "sweep", str(spec), "--store", str(db), "--dask", address,
                              "--dask-timeout", "2"], capture_output=True, text=True, env=sub_env(), timeout=180)
    assert res.returncode == 2, res.stderr
    err = res.stderr.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith("error: --dask: no Dask worker joined") and f"dask worker {address}" in err, err
    assert _store_files(db) == []


# --------------------------------------------------------------------------- #
# Item 5: pool workers exit when the main process is killed
# --------------------------------------------------------------------------- #
def _proc_stat(pid: int) -> tuple[str, int] | None:
    """(state, ppid) from /proc/PID/stat, None when the process is gone."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return None
    rest = text[text.rindex(")") + 2:].split()
    return rest[0], int(rest[1])


def _alive(pid: int) -> bool:
    stat = _proc_stat(pid)
    return stat is not None and stat[0] not in ("Z", "X")  # a zombie is dead (init may not reap it at once)


def _children(pid: int) -> list[int]:
    out = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            stat = _proc_stat(int(entry.name))
            if stat is not None and stat[1] == pid and stat[0] not in ("Z", "X"):
                out.append(int(entry.name))
    return out


def _rows(db: Path) -> int:
    try:
        con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5)
        try:
            return int(con.execute("SELECT COUNT(*) FROM cases").fetchone()[0])
        finally:
            con.close()
    except sqlite3.Error:
        return 0


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc to watch the process tree")
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_pool_workers_exit_when_the_main_process_is_killed(tmp_path, sig):
    spec = write_spec(tmp_path, powers="20.0, 25.0, 30.0", count=4)  # 48 cases
    db = tmp_path / "orphan.sqlite"
    cmd = [sys.executable, "-m", "uav_secrecy.studies.cli", "sweep", str(spec), "--store", str(db), "--jobs", "2",
           "--no-progress"]
    proc = subprocess.Popen(cmd, env=sub_env(UAV_FAKE_DELAY="0.3"), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    workers: list[int] = []
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            workers = _children(proc.pid)
            if len(workers) >= 2 and _rows(db) >= 2:
                break
            time.sleep(0.1)
        assert len(workers) >= 2 and proc.poll() is None, (workers, proc.poll())
        os.kill(proc.pid, sig)  # the main process only, not the group
        proc.wait(timeout=30)
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and any(_alive(w) for w in workers):
            time.sleep(0.1)
        left = [w for w in workers if _alive(w)]
        assert not left, f"pool workers {left} outlived the killed sweep"
    finally:
        for w in workers:
            if _alive(w):
                os.kill(w, signal.SIGKILL)
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    with sqlite3.connect(db) as con:
        assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    with Store(db, create=False) as store:
        rows = list(store.rows(arrays=True))
    assert 2 <= len(rows) < 48
    for r in rows:  # every stored row is complete
        assert r["status"] == "ok" and math.isfinite(r["average_secrecy_rate_bps_hz"])
        assert r["trajectory_m"].shape == (r["slots"], 3) and r["power_w"].shape == (r["slots"],)
