"""Studies at scale: spec validation, deterministic expansion, SQLite store with resume
(including a sweep killed with SIGKILL), failure recording, export, Dask, plots; and the runner's and export's
faults: malformed Dask addresses, a scheduler without workers, pool workers of a killed sweep, file modes,
error messages that name the argument as typed.

Most tests use ``fake_solve`` below (fast, deterministic, fails on purpose at ``uav.max_power_dbm = 13``)
through the spec's ``study.solver``; one test runs the real solver on two tiny cases.
"""

from __future__ import annotations

import csv
import json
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

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import console_script, store_rows

from uav_secrecy import ScenarioError
from uav_secrecy.studies import Store, draw_topology, expand_cases, export_store, load_spec, plot_study, plots, run_study
from uav_secrecy.studies.cli import main as studies_main
from uav_secrecy.studies.runner import DASK_FORMS, parse_dask_address

TESTS = Path(__file__).resolve().parent
ROOT = TESTS.parent
MODULE = Path(__file__).stem  # importable as a top-level module (tests/ is on sys.path)


# --------------------------------------------------------------------------- #
# A fake solver with the solve_mobile signature
# --------------------------------------------------------------------------- #
_BONUS = {"proposed": 0.30, "2d": 0.10, "fhf-adaptive": 0.05, "fhf-constant": 0.0}


def fake_solve(scenario, scheme="proposed", mode=None, duration_s=None, *, method="reference",
               fixed_altitude_m=200.0, **_):
    delay = float(os.environ.get("UAV_FAKE_DELAY", "0"))
    if delay:
        time.sleep(delay)
    if scenario.uav.max_power_dbm == 13.0 and scheme == "2d":
        raise RuntimeError("fake failure at 13 dBm")
    n = scenario.mission.num_slots
    spread = float(np.linalg.norm(scenario.nodes.receivers.mean(0) - scenario.nodes.eavesdroppers.mean(0)))
    rate = 0.5 + 0.02 * scenario.uav.max_power_dbm + _BONUS[scheme] + 1e-3 * spread
    rate -= 0.2 * (scenario.eavesdropper_mode == "colluding")
    traj = np.column_stack([np.linspace(0, 1, n), np.zeros(n), np.full(n, fixed_altitude_m)])
    return {"scheme": scheme, "eavesdropper_mode": scenario.eavesdropper_mode, "method": method,
            "duration_s": scenario.mission.duration_s, "slots": n, "average_secrecy_rate_bps_hz": rate,
            "trajectory_m": traj, "power_w": np.ones(n), "secrecy_rate_bps_hz": np.full(n, rate), "iterations": 3,
            "converged": True, "status": 0, "message": "fake", "wall_time_s": delay}


FAKE_SPEC = f"""
[study]
name = "fake"
base = "paper"
schemes = ["proposed", "2d"]
modes = ["non-colluding", "colluding"]
solver = "{MODULE}:fake_solve"

[grid]
"uav.max_power_dbm" = [{{powers}}]
"mission.duration_s" = [50.0]

[topologies]
count = {{count}}
seed = 3
region_m = [[-400.0, 400.0], [0.0, 600.0]]
receivers = 3
eavesdroppers = 2
min_separation_m = 50.0
"""


def write_spec(tmp_path: Path, text: str = "", *, powers="20.0, 30.0", count=3, name="spec.toml") -> Path:
    path = tmp_path / name
    path.write_text(text or FAKE_SPEC.format(powers=powers, count=count), encoding="utf-8")
    return path


def sub_env(**extra) -> dict[str, str]:
    env = dict(os.environ, MPLBACKEND="Agg", **extra)
    env["PYTHONPATH"] = os.pathsep.join([str(TESTS), env.get("PYTHONPATH", "")]).strip(os.pathsep)
    env.pop("UAV_SECRECY_DEBUG", None)
    return env


# --------------------------------------------------------------------------- #
# Spec validation
# --------------------------------------------------------------------------- #
BASE = '[study]\nbase = "paper"\nschemes = ["proposed"]\n'


@pytest.mark.parametrize("text, key, words", [
    ("[studdy]\nbase='paper'\n", "studdy", "did you mean 'study'"),
    (BASE + "shemes = ['2d']\n", "study.shemes", "did you mean 'schemes'"),
    (BASE + "[grid]\n'mission.duraton_s' = [40.0]\n", "mission.duraton_s", "did you mean 'duration_s'"),
    (BASE + "[grid]\n'foo.bar' = [1]\n", "foo.bar", "unknown scenario key"),
    (BASE + "[grid]\n'mission.duration_s' = []\n", "mission.duration_s", "empty grid"),
    (BASE + "[grid]\n'channel.path_loss_exponent' = [2.0, 5.0]\n", "path_loss_exponent", "outside [2, 4]"),
    (BASE + "[grid]\n'mission.duration_s' = [30.0]\n", "mission.duration_s", "too short"),
    ('[study]\nbase = "paper"\nschemes = ["3d"]\n', "study.schemes", "unknown value"),
    ('[study]\nbase = "paper"\nmodes = []\n', "study.modes", "is empty"),
    ('[study]\nbase = "nope.toml"\n', "study.base", "does not exist"),
    ('[study]\nbase = "paper"\nmethods = ["warp"]\n', "study.methods", "not available"),
    ('[study]\nbase = "paper"\nsolver = "no_such_mod:f"\n', "study.solver", "cannot import"),
    (BASE + "[topologies]\ncount = 2\nregion_m = [[0.0, 100.0], [0.0, 100.0]]\nreceivers = 10\n"
            "min_separation_m = 80.0\n", "topologies.min_receiver_separation_m", "cannot fit"),
    (BASE + "[topologies]\ncount = 2\nregion_m = [[0.0, 100.0], [0.0, 100.0]]\nreceivers = 2\n"
            "eavesdroppers = 1\nmin_receiver_eavesdropper_m = 500.0\n", "min_receiver_eavesdropper_m", "diagonal"),
    (BASE + "[topologies]\ncount = 2\nregion_m = [[0.0, 100.0], [0.0, 100.0]]\nreceivers = 6\nmax_attempts = 3\n"
            "min_separation_m = 45.0\n", "topologies.min_separation_m", "could not place"),
    (BASE + "[topologies]\ncount = 2\nregion_m = [[100.0, 0.0], [0.0, 100.0]]\nreceivers = 2\n",
     "topologies.region_m", "min < max"),
    (BASE + "[topologies]\ncount = 2\nregion_m = [[0.0, 900.0], [0.0, 900.0]]\nreceivers = 2\n"
            "[grid]\n'nodes.receivers' = [[[0.0, 1.0]]]\n", "nodes.receivers", "conflicts with [topologies]"),
])
def test_bad_specs_fail_before_any_work(tmp_path, text, key, words):
    path = write_spec(tmp_path, text)
    with pytest.raises(ScenarioError) as err:
        load_spec(path)
    msg = str(err.value)
    assert "\n" not in msg and key in msg and words in msg, msg


def test_bad_spec_cli_one_line_exit_2_and_no_store(tmp_path, capsys):
    path = write_spec(tmp_path, BASE + "[grid]\n'mission.duration_s' = []\n")
    store = tmp_path / "s.sqlite"
    assert studies_main(["sweep", str(path), "--store", str(store)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and len(err.splitlines()) == 1 and "empty grid" in err
    assert not store.exists()


# --------------------------------------------------------------------------- #
# Deterministic expansion
# --------------------------------------------------------------------------- #
def test_expansion_is_deterministic_and_topologies_honour_separations(tmp_path):
    a = expand_cases(load_spec(write_spec(tmp_path, count=5)))
    b = expand_cases(load_spec(write_spec(tmp_path, count=5, name="again.toml")))
    assert [c.key for c in a] == [c.key for c in b]
    assert len(a) == 5 * 2 * 2 * 2 and len({c.key for c in a}) == len(a)
    # topology i does not depend on count; all modes/schemes/grid points share it
    small = expand_cases(load_spec(write_spec(tmp_path, count=2, name="small.toml")))
    assert [c.key for c in small] == [c.key for c in a if c.topology < 2]
    t0 = {json.dumps(json.loads(c.scenario_json)["nodes"]["receivers"]) for c in a if c.topology == 0}
    assert len(t0) == 1
    spec = load_spec(write_spec(tmp_path, count=5)).topologies
    for i in range(20):
        rec, eve = draw_topology(spec, 3, 2, i)
        pts = np.vstack([rec, eve])
        d = np.hypot(*(pts[:, None] - pts[None]).transpose(2, 0, 1))[np.triu_indices(5, 1)]
        assert d.min() >= 50.0 - 1e-6
        assert (pts[:, 0] >= -400).all() and (pts[:, 0] <= 400).all() and (pts[:, 1] >= 0).all()
    other = draw_topology(type(spec)(**{**spec.__dict__, "seed": 4}), 3, 2, 0)
    assert not np.allclose(other[0], draw_topology(spec, 3, 2, 0)[0])


# --------------------------------------------------------------------------- #
# Store, resume, failures, export
# --------------------------------------------------------------------------- #
def test_store_resume_failures_and_export(tmp_path):
    spec = load_spec(write_spec(tmp_path, powers="13.0, 30.0", count=2))
    cases = expand_cases(spec)
    db = tmp_path / "s.sqlite"
    with Store(db) as store:
        from uav_secrecy.studies import run_cases

        store.register_study(spec.name, spec.to_dict(), cases)
        run_cases(cases[:5], store, jobs=1)  # a partial sweep
        report = run_study(spec, store, jobs=2)
        assert report.total == len(cases) == 16 and report.skipped == 5 and report.ran == 11
        # failures (2d at 13 dBm) are recorded with their message and the sweep went on
        assert report.summary["failed"] == 4 and report.summary["ok"] == 12
        again = run_study(spec, store, jobs=2)
        assert again.ran == 0 and again.skipped == 16
        rows = list(store.rows(spec.name, arrays=True))
    con = sqlite3.connect(db)
    assert con.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert con.execute("SELECT COUNT(*), COUNT(DISTINCT case_key) FROM cases").fetchone() == (16, 16)
    failed = con.execute("SELECT error_type, error, scheme FROM cases WHERE status='failed'").fetchall()
    assert {f[2] for f in failed} == {"2d"} and all(f[0] == "RuntimeError" and "13 dBm" in f[1] for f in failed)
    assert con.execute("SELECT value FROM meta WHERE key='schema_version'").fetchone()[0] == "1"
    con.close()
    ok = [r for r in rows if r["status"] == "ok"]
    assert ok[0]["trajectory_m"].shape == (100, 3) and ok[0]["power_w"].shape == (100,)
    assert ok[0]["package_version"] and ok[0]["case_time_s"] is not None
    assert json.loads(ok[0]["scenario_json"])["uav"]["max_power_dbm"] == ok[0]["params"]["uav.max_power_dbm"]

    with Store(db, create=False) as store:
        out, n = export_store(store, tmp_path / "s.csv")
        assert n == 16
        with open(out, newline="") as fh:
            table = list(csv.DictReader(fh))
        assert len(table) == 16 and "uav.max_power_dbm" in table[0] and "gap" in table[0]
        assert len(json.loads(table[0]["trajectory_m"])) == 100
        try:
            import pyarrow.parquet as pq
        except ImportError:
            with pytest.raises(ScenarioError, match="pip install"):
                export_store(store, tmp_path / "s.parquet")
        else:
            out, n = export_store(store, tmp_path / "s.parquet")
            t = pq.read_table(out)
            assert t.num_rows == 16 and len(t.column("trajectory_m")[0].as_py()) == 100
        # retrying failures replaces them; nothing is duplicated
        retry = run_study(spec, store, jobs=1, retry_failed=True)
        assert retry.ran == 4 and retry.failed == 4
        assert store.count(spec.name) == {"ok": 12, "failed": 4}


def test_sweep_killed_with_sigkill_then_resumed(tmp_path):
    spec = write_spec(tmp_path, powers="20.0, 25.0, 30.0", count=4)  # 48 cases
    db = tmp_path / "kill.sqlite"
    cmd = [sys.executable, "-m", "uav_secrecy.studies.cli", "sweep", str(spec), "--store", str(db), "--jobs", "2",
           "--no-progress"]
    proc = subprocess.Popen(cmd, env=sub_env(UAV_FAKE_DELAY="0.15"), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True)
    deadline = time.time() + 30
    n_before = 0
    while time.time() < deadline:
        time.sleep(0.1)
        if db.exists():
            try:
                with sqlite3.connect(db, timeout=5) as con:
                    n_before = con.execute("SELECT COUNT(*) FROM cases").fetchone()[0]
            except sqlite3.OperationalError:
                continue
            if n_before >= 6:
                break
    os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its pool workers, mid-sweep
    proc.wait(timeout=10)
    assert proc.returncode == -signal.SIGKILL
    with sqlite3.connect(db) as con:
        before = {r[0] for r in con.execute("SELECT case_key FROM cases")}
    assert 6 <= len(before) < 48
    done = subprocess.run(cmd, env=sub_env(), capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert f"{len(before)} already in" in done.stdout + done.stderr
    with sqlite3.connect(db) as con:
        keys = [r[0] for r in con.execute("SELECT case_key FROM cases")]
        assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    assert len(keys) == len(set(keys)) == 48 and before <= set(keys)
    assert {c.key for c in expand_cases(load_spec(spec))} == set(keys)


def test_dask_local_cluster(tmp_path):
    pytest.importorskip("distributed")
    from distributed import Client, LocalCluster

    spec = load_spec(write_spec(tmp_path, powers="13.0, 30.0", count=2))
    old = os.environ.get("PYTHONPATH")
    os.environ["PYTHONPATH"] = os.pathsep.join(p for p in (str(TESTS), old) if p)  # workers import fake_solve
    try:
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
                Client(cluster) as client, Store(tmp_path / "d.sqlite") as store:
            report = run_study(spec, store, dask=client)
            assert report.backend == "dask" and report.ran == 16 and report.failed == 4
            assert len({w for w in (r["worker"] for r in store.rows(spec.name))}) >= 1
            assert run_study(spec, store, dask=client).ran == 0
    finally:
        if old is None:
            os.environ.pop("PYTHONPATH", None)
        else:
            os.environ["PYTHONPATH"] = old


def test_plots_and_cli_commands(tmp_path, capsys):
    spec = write_spec(tmp_path, powers="20.0, 30.0", count=3)
    db = tmp_path / "p.sqlite"
    assert studies_main(["sweep", str(spec), "--store", str(db), "--jobs", "1", "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "24 run now (24 ok, 0 failed)" in out and "3D over 2D, non-colluding: median gain 0.2000" in out
    assert studies_main(["sweep", str(spec), "--store", str(db), "--dry-run"]) == 0
    assert "24 already in" in capsys.readouterr().out
    assert studies_main(["plot-study", str(db), "--out", str(tmp_path / "fig")]) == 0
    names = sorted(p.name for p in (tmp_path / "fig").iterdir())
    assert names == ["gain_cdf.png", "rate_cdf.png", "rate_vs_uav.max_power_dbm.png".replace(".max", "_max")]
    assert all((tmp_path / "fig" / n).stat().st_size > 5000 for n in names)
    assert studies_main(["plot-study", str(db), "--out", str(tmp_path / "fig2"), "--x", "topology.receivers",
                         "--format", "pdf"]) == 0
    assert (tmp_path / "fig2" / "rate_vs_topology_receivers.pdf").exists()
    assert studies_main(["plot-study", str(db), "--x", "uav.max_power"]) == 2
    assert "did you mean 'uav.max_power_dbm'" in capsys.readouterr().err
    assert studies_main(["export", str(tmp_path / "missing.sqlite"), "--out", str(tmp_path / "x.csv")]) == 2
    assert studies_main(["export", str(db), "--out", str(tmp_path / "x.txt")]) == 2


def test_real_solver_two_cases(tmp_path):
    text = ('[study]\nname = "real"\nbase = "paper"\nschemes = ["proposed", "2d"]\nmodes = ["non-colluding"]\n'
            '[solver]\nmax_iterations = 3\n[grid]\n"mission.duration_s" = [42.0]\n"mission.slot_s" = [1.0]\n')
    spec = load_spec(write_spec(tmp_path, text))
    with Store(tmp_path / "r.sqlite") as store:
        report = run_study(spec, store, jobs=1)
        assert report.ok == 2, report.failures
        rows = list(store.rows("real", arrays=True))
    assert all(r["trajectory_m"].shape == (42, 3) and math.isfinite(r["average_secrecy_rate_bps_hz"]) for r in rows)


def test_main_cli_registration_if_present():
    from uav_secrecy.cli import app

    if "sweep" not in app.commands:
        pytest.skip("sweep/export/plot-study not registered in uav_secrecy.cli yet")
    assert {"sweep", "export", "plot-study"} <= set(app.commands)


def test_keyboard_interrupt_keeps_finished_cases_and_exits_130(tmp_path):
    spec = write_spec(tmp_path, powers="20.0, 30.0", count=6)  # 48 cases
    db = tmp_path / "i.sqlite"
    cmd = [sys.executable, "-m", "uav_secrecy.studies.cli", "sweep", str(spec), "--store", str(db), "--jobs", "2"]
    proc = subprocess.Popen(cmd, env=sub_env(UAV_FAKE_DELAY="0.2"), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.time() + 30
    while time.time() < deadline:
        time.sleep(0.1)
        try:
            with sqlite3.connect(db, timeout=5) as con:
                if con.execute("SELECT COUNT(*) FROM cases").fetchone()[0] >= 4:
                    break
        except sqlite3.OperationalError:
            continue
    proc.send_signal(signal.SIGINT)  # the parent only: it must stop its workers itself
    out, err = proc.communicate(timeout=20)
    assert proc.returncode == 130, err
    assert "INTERRUPTED" in out and "rerun the same command to resume" in err
    with sqlite3.connect(db) as con:
        n = con.execute("SELECT COUNT(*) FROM cases").fetchone()[0]
    assert 4 <= n < 48


def _kernel_threads() -> int:
    import numba

    return int(numba.get_num_threads())


@pytest.mark.parametrize("init", ["experiments", "studies"])
def test_pool_workers_share_the_cores_kernel_threads(init):
    """jobs workers x numba threads must not oversubscribe the cores: each worker gets cores // jobs."""
    import os
    from concurrent.futures import ProcessPoolExecutor

    from uav_secrecy.experiments.cases import _worker_init as cases_init
    from uav_secrecy.studies.runner import _worker_init as study_init

    cores = os.cpu_count() or 1
    for jobs in (1, 2):
        fn = cases_init if init == "experiments" else study_init
        with ProcessPoolExecutor(max_workers=1, initializer=fn, initargs=(os.getpid(), False, jobs)) as pool:
            assert pool.submit(_kernel_threads).result() == max(1, cores // jobs)


# --- runner and export faults: bad Dask addresses, killed sweeps, file modes, error messages ---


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

    ``.venv/bin/python tests/test_studies.py`` prints them (the numbers in docs/reliability.md).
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


# --------------------------------------------------------------------------- #
# the channel model as a sweep parameter
# --------------------------------------------------------------------------- #
def test_channel_model_and_environment_are_sweep_parameters(tmp_path):
    """A grid over channel.model x channel.environment: the environment applies to the model that has it (one
    free-space case, not one per environment), every case is solved under its own law, and the store's rows
    carry both parameters."""
    spec_path = tmp_path / "plos.toml"
    spec_path.write_text('[study]\nname = "plos"\nbase = "paper"\nschemes = ["fhf-adaptive"]\nmodes = ["colluding"]\n'
                         'methods = ["fast"]\n[grid]\n"channel.model" = ["free-space", "probabilistic-los"]\n'
                         '"channel.environment" = ["urban", "highrise-urban"]\n"mission.duration_s" = [45.0]\n')
    spec = load_spec(spec_path)
    cases = expand_cases(spec)
    got = sorted((dict(c.params)["channel.model"], dict(c.params)["channel.environment"]) for c in cases)
    assert got == [("free-space", None), ("probabilistic-los", "highrise-urban"), ("probabilistic-los", "urban")]
    for c in cases:
        ch = json.loads(c.scenario_json)["channel"]
        assert ch.get("model", "free-space") == dict(c.params)["channel.model"]
        assert ch.get("environment") == dict(c.params)["channel.environment"]
    store = Store(tmp_path / "plos.sqlite")
    run_study(spec, store, jobs=1)
    path, _ = export_store(store, tmp_path / "plos.csv")
    rows = list(csv.DictReader(open(path)))
    rates = {(r["channel.model"], r["channel.environment"]): float(r["average_secrecy_rate_bps_hz"]) for r in rows}
    assert len(rates) == 3 and len(set(rates.values())) == 3


def test_a_channel_key_without_its_model_in_the_grid_is_one_line():
    import tomllib

    data = tomllib.loads('[study]\nname = "x"\nbase = "paper"\n[grid]\n"channel.environment" = ["urban"]\n')
    from uav_secrecy.studies.spec import parse_spec

    with pytest.raises(ScenarioError, match=r'grid\."channel\.environment": is a key of model .probabilistic-los.'):
        parse_spec(data)


# --------------------------------------------------------------------------- #
# Issue #29 item 12: the examples, and the study figures' axes
# --------------------------------------------------------------------------- #
def test_examples_ship_with_the_package_and_sweep_writes_one(tmp_path, capsys):
    """`examples/` was not in the wheel, yet sweep's error pointed pip users to examples/study_quick.toml; the
    quick example used the slow reference back end (147 s for 32 cases)."""
    from importlib import resources

    shipped = sorted(p.name for p in resources.files("uav_secrecy.studies").joinpath("examples").iterdir()
                     if p.name.endswith(".toml"))
    assert shipped == ["study_quick.toml", "study_random_topologies.toml", "study_uncertainty.toml"], shipped
    import fnmatch
    import tomllib

    from conftest import ROOT

    globs = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["uav_secrecy"]
    assert all(any(fnmatch.fnmatch(f"studies/examples/{name}", g) for g in globs) for name in shipped), globs  # in the wheel
    assert studies_main(["sweep", "--example", "quick"]) == 0
    text = capsys.readouterr().out
    path = tmp_path / "study.toml"
    path.write_text(text, encoding="utf-8")
    spec = load_spec(path)  # a valid spec wherever it is written
    assert spec.name == "quick" and spec.methods == ("fast",) and "examples/" not in text
    assert "uav-secrecy sweep --example quick > study_quick.toml" in text
    assert studies_main(["sweep", str(tmp_path / "missing.toml")]) == 2
    err = capsys.readouterr().err
    assert "uav-secrecy sweep --example quick > study.toml" in err and err.count("\n") == 1, err
    assert studies_main(["sweep"]) == 2 and "--example" in capsys.readouterr().err
    assert studies_main(["sweep", "--example", "nosuch"]) == 2


def test_study_figures_label_their_axes_for_people(tmp_path, monkeypatch):
    from uav_secrecy.studies import plots

    labels = []
    save = plots._save

    def spy(plt, fig, path):
        labels.extend(ax.get_xlabel() for ax in fig.axes)
        return save(plt, fig, path)

    monkeypatch.setattr(plots, "_save", spy)
    rows = [{"status": "ok", "scheme": s, "mode": "colluding", "method": "fast", "average_secrecy_rate_bps_hz": r,
             "params": {"mission.duration_s": T}} for s, r in (("proposed", 1.0), ("2d", 0.9)) for T in (42.0, 50.0)]
    plots.plot_rate_vs(rows, "mission.duration_s", tmp_path / "t.png")
    plots.plot_rate_vs(rows, "mission.max_climb_mps", tmp_path / "c.png")  # not swept: nothing to draw
    assert labels == ["mission duration T (s)"], labels
    assert plots.axis_label("mission.max_climb_mps") == "maximum climb speed (m/s)"
    assert plots.axis_label("topology.eavesdroppers") == "number of eavesdroppers J"
    assert plots.axis_label("channel.some_new_key_db") == "channel some new key (dB)"
