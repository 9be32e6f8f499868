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

from conftest import console_script, store_rows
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
            if len(workers) >= 2 and store_rows(db) >= 2:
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


# --------------------------------------------------------------------------- #
# Item 8: legend medians are the medians of the data
# --------------------------------------------------------------------------- #
def _rows_for_plots() -> list[dict]:
    """Rates chosen so that the median of the ECDF step array (smallest value repeated) differs from the
    data's median: [1.0, 1.9992, 2.5] -> steps [1.0, 1.0, 1.9992, 2.5], median 1.4996 (data: 1.9992)."""
    rates = {("proposed", "non-colluding"): [1.0, 1.9992, 2.5], ("2d", "non-colluding"): [0.5, 0.61, 0.9],
             ("proposed", "colluding"): [0.7, 0.8, 1.3, 1.31], ("2d", "colluding"): [0.1, 0.2, 0.25, 1.0]}
    rows = []
    for (scheme, mode), values in rates.items():
        for topo, v in enumerate(values):
            rows.append({"study": "s", "status": "ok", "scheme": scheme, "mode": mode, "method": "reference",
                         "topology": topo, "receivers": 3, "eavesdroppers": 2, "params": {},
                         "average_secrecy_rate_bps_hz": v})
    return rows


def _legends(monkeypatch, fn, rows, path) -> list[list[str]]:
    seen = []

    def spy(plt, fig, p):
        seen.append([[t.get_text() for t in ax.get_legend().get_texts()] for ax in fig.axes])
        plt.close(fig)
        return p

    monkeypatch.setattr(plots, "_save", spy)
    assert fn(rows, path) == path
    return seen[0]


def _legend_median(text: str) -> float:
    return float(re.search(r"median (-?[0-9.]+)\)", text).group(1))


def test_rate_cdf_legend_quotes_the_median_of_the_data(monkeypatch, tmp_path):
    rows = _rows_for_plots()
    legends = _legends(monkeypatch, plots.plot_rate_cdf, rows, tmp_path / "rate_cdf.png")
    for mode, texts in zip(["non-colluding", "colluding"], legends):
        for text in texts:
            scheme = text.split(" ")[0]
            data = [r["average_secrecy_rate_bps_hz"] for r in rows if r["mode"] == mode and r["scheme"] == scheme]
            assert _legend_median(text) == round(statistics.median(data), 4), (text, data)
    assert "proposed (median 1.9992)" in legends[0]


def test_gain_cdf_legend_quotes_the_median_of_the_data(monkeypatch, tmp_path):
    rows = _rows_for_plots()
    (texts,) = _legends(monkeypatch, plots.plot_gain_cdf, rows, tmp_path / "gain_cdf.png")
    gains = plots.matched_gains(rows)
    for text in texts:
        mode = text.split(" ")[0]
        data = [g["gain"] for g in gains[mode]]
        assert _legend_median(text) == round(statistics.median(data), 4), (text, data)
        assert f"n={len(data)}" in text


def test_plot_study_legend_matches_the_sweep_summary(monkeypatch, tmp_path):
    spec = load_spec(write_spec(tmp_path, powers="20.0, 30.0", count=3))
    with Store(tmp_path / "m.sqlite") as store:
        report = run_study(spec, store, jobs=1)
        rows = list(store.rows(spec.name))
    legends = _legends(monkeypatch, plots.plot_rate_cdf, rows, tmp_path / "r.png")
    summary = report.summary["median_rate_bps_hz"]
    for mode, texts in zip(["non-colluding", "colluding"], legends):
        for text in texts:
            scheme = text.split(" ")[0]
            assert f"{summary[f'{scheme} / {mode}']:.4f}" in text, (text, summary)


# --------------------------------------------------------------------------- #
# Item 13: export files respect the umask
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("umask", [0o022, 0o027, 0o002])
@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
def test_export_file_mode_follows_the_umask(tmp_path, umask, suffix):
    if suffix == ".parquet":
        pytest.importorskip("pyarrow")
    spec = load_spec(write_spec(tmp_path, powers="20.0", count=1))
    db = tmp_path / "u.sqlite"
    with Store(db) as store:
        run_study(spec, store, jobs=1)
    out = tmp_path / f"u{suffix}"
    old = os.umask(umask)
    try:
        with Store(db, create=False) as store:
            path, n = export_store(store, out)
    finally:
        os.umask(old)
    assert n == 4 and path == out
    assert out.stat().st_mode & 0o777 == 0o666 & ~umask, oct(out.stat().st_mode)
    assert [p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")] == []
    if suffix == ".csv":
        with open(out, newline="") as fh:
            assert len(list(csv.DictReader(fh))) == 4


def test_failed_export_leaves_the_old_file_untouched(tmp_path, monkeypatch):
    spec = load_spec(write_spec(tmp_path, powers="20.0", count=1))
    db = tmp_path / "u.sqlite"
    with Store(db) as store:
        run_study(spec, store, jobs=1)
    out = tmp_path / "u.csv"
    out.write_text("old\n")
    import csv as csv_module

    def boom(*a, **k):
        raise RuntimeError("disk full")

    monkeypatch.setattr(csv_module.DictWriter, "writerow", boom)
    with Store(db, create=False) as store, pytest.raises(RuntimeError):
        export_store(store, out)
    assert out.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["spec.toml", "u.csv", "u.sqlite"]


# --------------------------------------------------------------------------- #
# Item 15: errors name the positional STORE argument
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("command", [["export", "--out", "x.csv"], ["plot-study", "--out", "figs"]])
def test_missing_store_error_names_the_positional_argument(tmp_path, capsys, command, monkeypatch):
    monkeypatch.chdir(tmp_path)
    name, *opts = command
    assert studies_main([name, "nosuch.sqlite", *opts]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: STORE: store 'nosuch.sqlite' does not exist; ") and "--store`" not in err[:30], err
    assert len(err.splitlines()) == 1
    assert not (tmp_path / "nosuch.sqlite").exists() and not (tmp_path / "x.csv").exists()


def test_store_errors_name_the_argument_as_typed(tmp_path, capsys):
    (tmp_path / "adir").mkdir()
    junk = tmp_path / "junk.sqlite"
    junk.write_bytes(b"this is not sqlite" * 100)
    assert studies_main(["export", str(tmp_path / "adir"), "--out", str(tmp_path / "x.csv")]) == 2
    err = capsys.readouterr().err
    assert "STORE" in err and "--store" not in err, err  # click's own check of the argument
    assert studies_main(["plot-study", str(junk), "--out", str(tmp_path / "f")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: STORE: ") and "not a usable SQLite study store" in err, err
    spec = write_spec(tmp_path)
    assert studies_main(["sweep", str(spec), "--store", str(tmp_path / "adir")]) == 2  # an option there
    assert "--store" in capsys.readouterr().err


def test_plot_study_without_ok_cases_names_store(tmp_path, capsys):
    spec = load_spec(write_spec(tmp_path, powers="20.0", count=1))
    db = tmp_path / "e.sqlite"
    with Store(db) as store:
        store.register_study(spec.name, spec.to_dict(), [])
    assert studies_main(["plot-study", str(db), "--out", str(tmp_path / "f")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: STORE: ") and "no finished ok cases" in err, err


def test_main_cli_export_names_store(tmp_path):
    res = subprocess.run([*console_script(), "export", "nosuch.sqlite", "--out", "x.csv"], capture_output=True,
                         text=True, cwd=tmp_path, env=sub_env(), timeout=120)
    assert res.returncode == 2
    assert res.stderr.startswith("error: STORE: store 'nosuch.sqlite' does not exist; "), res.stderr


def test_port_that_accepts_but_is_not_a_scheduler_times_out(tmp_path):
    """``Client(addr, timeout=...)`` waits forever for the handshake of a non-Dask server (dask/distributed#8071)."""
    pytest.importorskip("distributed")
    import socket
    import threading

    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(16)
    held: list[socket.socket] = []

    def accept_and_hold() -> None:
        while True:
            try:
                conn, _ = server.accept()
            except OSError:
                return
            held.append(conn)  # never answers

    threading.Thread(target=accept_and_hold, daemon=True).start()
    address = f"tcp://127.0.0.1:{server.getsockname()[1]}"
    spec = write_spec(tmp_path)
    db = tmp_path / "q.sqlite"
    try:
        res = subprocess.run([*console_script(), "sweep", str(spec), "--store", str(db), "--dask", address,
                              "--dask-timeout", "2"], capture_output=True, text=True, env=sub_env(), timeout=180)
    finally:
        server.close()
        for conn in held:
            conn.close()
    assert res.returncode == 2, res.stderr
    err = res.stderr.strip()
    assert len(err.splitlines()) == 1 and f"cannot connect to the Dask scheduler at {address}" in err, err
    assert "no Dask handshake within 2 s" in err, err
    assert _store_files(db) == []


def measure_orphan_exit(trials: int = 3) -> list[float | None]:
    """Seconds from SIGKILL of the sweep's main PID until all its pool workers are gone (None: > 30 s).

    ``.venv/bin/python tests/test_study_faults.py`` prints them (the numbers in docs/reliability.md).
    """
    import tempfile

    times: list[float | None] = []
    with tempfile.TemporaryDirectory() as tmp:
        spec = write_spec(Path(tmp), powers="20.0, 25.0, 30.0", count=4)
        for trial in range(trials):
            db = Path(tmp) / f"o{trial}.sqlite"
            proc = subprocess.Popen([sys.executable, "-m", "uav_secrecy.studies.cli", "sweep", str(spec), "--store",
                                     str(db), "--jobs", "2", "--no-progress"], env=sub_env(UAV_FAKE_DELAY="0.3"),
                                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
            deadline = time.monotonic() + 120
            while (len(_children(proc.pid)) < 2 or store_rows(db) < 2) and time.monotonic() < deadline:
                time.sleep(0.02)
            workers = _children(proc.pid)
            os.kill(proc.pid, signal.SIGKILL)
            t0 = time.monotonic()
            proc.wait()
            while any(_alive(w) for w in workers) and time.monotonic() - t0 < 30:
                time.sleep(0.01)
            left = [w for w in workers if _alive(w)]
            times.append(None if left else time.monotonic() - t0)
            for w in left:
                os.kill(w, signal.SIGKILL)
    return times


if __name__ == "__main__":  # pragma: no cover - measurement for the docs
    for i, t in enumerate(measure_orphan_exit()):
        print(f"trial {i}: pool workers gone {'more than 30 s' if t is None else f'{t:.2f} s'} after SIGKILL of the "
              "sweep's main process")
