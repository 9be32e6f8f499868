"""Fault injection and interruption.

* The SCA back end fails, returns NaN, an infeasible trajectory, a wrong shape or a worse point at a
  random step (seeded): ``solve_mobile`` must return the last verified-feasible iterate with the right
  status code and a message naming the step.
* The convex solver itself (``cvxpy.Problem.solve`` inside the reference back end) raises, reports a
  failure status or returns garbage values at a random step.
* Ctrl-C (SIGINT to the process group, as a terminal sends it) during ``uav-secrecy reproduce`` and
  ``uav-secrecy sweep``: exit 130 (or 0 if it had just finished), one ``error: interrupted`` line, no
  traceback, every finished case kept (valid cache files / store rows), and a rerun completes.

The campaign functions return observation dicts so that ``scripts/reliability_report.py`` reuses them.
"""

from __future__ import annotations

import json
import math
import os
import random
import signal
import subprocess
import time
from pathlib import Path
from typing import Any

import cvxpy as cp
import numpy as np
import pytest

from conftest import console_script, store_rows

from uav_secrecy import load_scenario
from uav_secrecy.initial import fly_hover_fly
from uav_secrecy.mobile import (STATUS_DECREASE, STATUS_INFEASIBLE_STEP, STATUS_OK, STATUS_SOLVER_FAILED,
                                register_method, solve_mobile)
from uav_secrecy.trajectory import LENGTH_UNIT_M, SCAStep, TrajectoryProblem
from uav_secrecy.trajectory import reference

DURATION = 41.0  # 82 slots; the reference AO takes ~5 iterations here
MAX_IT = 8

FAULTS = {
    "fail": STATUS_SOLVER_FAILED,         # success=False
    "nan": STATUS_INFEASIBLE_STEP,        # success=True, NaN trajectory
    "infeasible": STATUS_INFEASIBLE_STEP,  # success=True, speed limit broken
    "shape": STATUS_INFEASIBLE_STEP,      # success=True, wrong shape
    "worse": STATUS_DECREASE,             # success=True, feasible but worse (the fly-hover-fly start)
}


# --------------------------------------------------------------------------- #
# Back-end faults via register_method
# --------------------------------------------------------------------------- #
class FaultyBackend:
    """Wraps the reference SCA step; at step ``at`` (1-based) injects ``kind``."""

    def __init__(self, kind: str, at: int):
        self.kind, self.at, self.calls = kind, at, 0
        self.outputs: list[np.ndarray] = []  # trajectories the genuine steps returned

    def __call__(self, problem: TrajectoryProblem, trajectory, power_w, **kwargs) -> SCAStep:
        self.calls += 1
        if self.calls == self.at:
            x = np.asarray(trajectory, dtype=float)
            if self.kind == "raise":
                raise RuntimeError("injected solver crash")
            if self.kind == "fail":
                return SCAStep(x.copy(), float("nan"), False, "injected failure")
            if self.kind == "nan":
                return SCAStep(np.full_like(x, np.nan), 1e9, True, "injected NaN")
            if self.kind == "infeasible":
                bad = x.copy()
                bad[::2, 0] += 5 * problem.max_step  # zig-zag far beyond the speed limit
                return SCAStep(bad, 1e9, True, "injected infeasible point")
            if self.kind == "shape":
                return SCAStep(x[:-1].copy(), 1e9, True, "injected wrong shape")
            if self.kind == "worse":
                return SCAStep(fly_hover_fly(problem), 1e9, True, "injected worse point")
            raise AssertionError(self.kind)
        step = reference.sca_step(problem, trajectory, power_w, **kwargs)
        self.outputs.append(np.asarray(step.trajectory, dtype=float).copy())
        return step


def check_plan(res, scenario=None) -> dict[str, float]:
    """The returned plan satisfies every constraint; rates are finite and recomputed; history monotone."""
    sc = res.scenario if scenario is None else scenario
    problem = TrajectoryProblem.from_scenario(sc, fixed_altitude_m=res.fixed_altitude_m)
    traj = res.trajectory_m / LENGTH_UNIT_M
    viol = problem.violations(traj, res.power_w)
    assert problem.is_feasible(traj, res.power_w), viol
    assert np.all(np.isfinite(res.trajectory_m)) and np.all(np.isfinite(res.power_w))
    assert np.all(np.isfinite(res.secrecy_rate_bps_hz)) and math.isfinite(res.average_secrecy_rate_bps_hz)
    assert res.average_secrecy_rate_bps_hz == pytest.approx(problem.objective(traj, res.power_w), abs=1e-9)
    objs = [h["objective"] for h in res.history]
    assert all(b >= a - 1e-12 for a, b in zip(objs, objs[1:])), objs
    assert "\n" not in res.message and res.message
    return viol


def backend_fault_case(kind: str, seed: int) -> dict[str, Any]:
    """One injected back-end fault at a random step; returns an observation dict."""
    rng = random.Random(f"{kind}-{seed}")
    at = rng.randint(2 if kind == "worse" else 1, 4)
    name = f"faulty-{kind}-{seed}"
    backend = FaultyBackend(kind, at)
    register_method(name, backend)
    sc = load_scenario("paper")
    obs: dict[str, Any] = {"kind": kind, "seed": seed, "step": at}
    try:
        res = solve_mobile(sc, "proposed", duration_s=DURATION, method=name, max_iterations=MAX_IT, init="fhf")
    except Exception as exc:  # noqa: BLE001
        obs.update(outcome="raised", detail=f"{type(exc).__name__}: {exc}")
        return obs
    obs.update(status=res.status, message=res.message, iterations=res.iterations)
    if backend.calls < at:  # converged before the fault was reached
        obs["outcome"] = "not reached"
        return obs
    try:
        check_plan(res)
        kept = backend.outputs[at - 2] if at >= 2 else fly_hover_fly(TrajectoryProblem.from_scenario(res.scenario))
        assert np.allclose(res.trajectory_m / LENGTH_UNIT_M, kept, atol=1e-12, rtol=0), "plan is not iterate k-1"
        assert res.iterations == at - 1
        assert f"SCA step {at}" in res.message and f"kept iterate {at - 1}" in res.message, res.message
        assert res.status == FAULTS.get(kind, STATUS_SOLVER_FAILED), (res.status, res.message)
    except AssertionError as exc:
        obs.update(outcome="wrong", detail=str(exc)[:300])
        return obs
    obs["outcome"] = "last feasible iterate"
    return obs


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("kind", sorted(FAULTS))
def test_backend_fault_keeps_last_feasible_iterate(kind, seed):
    obs = backend_fault_case(kind, seed)
    assert obs["outcome"] in ("last feasible iterate", "not reached"), obs
    assert obs["outcome"] == "last feasible iterate" or obs["step"] > 2, obs


def test_backend_raising_keeps_last_feasible_iterate():
    obs = backend_fault_case("raise", 0)
    assert obs["outcome"] == "last feasible iterate", obs


# --------------------------------------------------------------------------- #
# Convex-solver faults inside the reference back end (cvxpy.Problem.solve patched)
# --------------------------------------------------------------------------- #
SOLVER_FAULTS = ("raise", "status", "garbage", "huge")


def solver_fault_case(monkeypatch, kind: str, seed: int) -> dict[str, Any]:
    """Patch ``cvxpy.Problem.solve`` so that every solve of SCA step ``at`` misbehaves."""
    rng = random.Random(f"solver-{kind}-{seed}")
    at = rng.randint(1, 4)
    state = {"step": 0}
    real_solve = cp.Problem.solve
    real_step = reference.sca_step

    def counting_step(*args, **kwargs):
        state["step"] += 1
        return real_step(*args, **kwargs)

    def fake_solve(self, *args, **kwargs):
        if state["step"] != at:
            return real_solve(self, *args, **kwargs)
        if kind == "raise":
            raise cp.error.SolverError("injected: solver crashed")
        if kind == "status":
            # pretend the solver gave up: no values, a failure status
            self._status = cp.SOLVER_ERROR
            return None
        out = real_solve(self, *args, **kwargs)
        noise = np.random.default_rng(seed)
        for var in self.variables():
            if var.value is not None:
                scale = 1e6 if kind == "huge" else 3.0
                var.value = var.value + scale * noise.standard_normal(var.shape)
        return out

    monkeypatch.setattr(reference, "sca_step", counting_step)
    monkeypatch.setattr(cp.Problem, "solve", fake_solve)
    name = f"counted-reference-{kind}-{seed}"
    register_method(name, counting_step)
    obs: dict[str, Any] = {"kind": kind, "seed": seed, "step": at}
    try:
        res = solve_mobile(load_scenario("paper"), "proposed", duration_s=DURATION, method=name, init="fhf",
                           max_iterations=MAX_IT)
    except Exception as exc:  # noqa: BLE001
        obs.update(outcome="raised", detail=f"{type(exc).__name__}: {exc}")
        return obs
    finally:
        monkeypatch.undo()
    obs.update(status=res.status, message=res.message)
    if state["step"] < at:
        obs["outcome"] = "not reached"
        return obs
    try:
        check_plan(res)
        assert res.status in (STATUS_OK, STATUS_SOLVER_FAILED, STATUS_INFEASIBLE_STEP, STATUS_DECREASE), res.status
        if kind in ("raise", "status"):
            assert res.status == STATUS_SOLVER_FAILED and f"SCA step {at} failed" in res.message, res.message
    except AssertionError as exc:
        obs.update(outcome="wrong", detail=str(exc)[:300])
        return obs
    obs["outcome"] = "feasible plan, status %d" % res.status
    return obs


@pytest.mark.parametrize("kind", SOLVER_FAULTS)
def test_convex_solver_fault(monkeypatch, kind):
    obs = solver_fault_case(monkeypatch, kind, 0)
    assert obs["outcome"].startswith("feasible plan") or obs["outcome"] == "not reached", obs


# --------------------------------------------------------------------------- #
# Ctrl-C during reproduce and sweep
# --------------------------------------------------------------------------- #
def _env() -> dict[str, str]:
    env = dict(os.environ, MPLBACKEND="Agg")
    env.pop("UAV_SECRECY_DEBUG", None)
    return env


def _valid_cache_files(cache: Path) -> tuple[int, list[str]]:
    """(number of valid finished-case files, names of damaged ones)."""
    ok, bad = 0, []
    if not cache.is_dir():
        return 0, bad
    for p in cache.glob("*.json"):
        if p.name.startswith("."):
            continue
        try:
            d = json.loads(p.read_text(encoding="utf-8"))
            assert isinstance(d, dict) and d
            ok += 1
        except (ValueError, AssertionError, UnicodeDecodeError):
            bad.append(p.name)
    return ok, bad


def _default_sigint() -> None:
    """Child set-up: default Ctrl-C handling, as in a terminal. A test run launched as a background job
    inherits SIGINT = ignored (POSIX shells do that), and Python then keeps ignoring it."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _sigint_group(proc: subprocess.Popen) -> None:
    try:
        os.killpg(proc.pid, signal.SIGINT)  # like Ctrl-C in a terminal: the whole foreground group
    except ProcessLookupError:
        pass


def _wait(proc: subprocess.Popen, timeout: float) -> tuple[int | None, str, str]:
    try:
        out, err = proc.communicate(timeout=timeout)
        return proc.returncode, out, err
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        return None, out, err


def _interrupt_after(args: list[str], count_done, min_done: int, timeout: float) -> dict[str, Any]:
    """Start ``args`` in its own process group, SIGINT the group once ``count_done() >= min_done``
    (or it finished / ``timeout`` passed), and wait up to 60 s for it to exit."""
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env(),
                            start_new_session=True, preexec_fn=_default_sigint)
    t0 = time.monotonic()
    seen = 0
    while proc.poll() is None and time.monotonic() - t0 < timeout:
        seen = count_done()
        if seen >= min_done:
            break
        time.sleep(0.05)
    finished_before = proc.poll() is not None
    t_int = time.monotonic()
    _sigint_group(proc)
    rc, stdout, stderr = _wait(proc, 60)
    return {"seen_before_sigint": seen, "finished_before_sigint": finished_before, "rc": rc,
            "exit_s": round(time.monotonic() - t_int, 2), "stderr": stderr.strip()[-600:], "stdout_bytes": len(stdout)}


def interrupt_reproduce(out: Path, *, jobs: int = 2, min_done: int = 4, timeout: float = 600) -> dict[str, Any]:
    """Start ``reproduce --quick``, SIGINT once ``min_done`` cases are cached (an event, not a delay),
    then rerun to completion. ``exit_s`` is the time from SIGINT to exit (reported, not asserted tightly)."""
    args = [*console_script(), "reproduce", "--quick", "--out", str(out), "--jobs", str(jobs), "--json"]
    obs: dict[str, Any] = {"command": "reproduce --quick --jobs %d" % jobs,
                           **_interrupt_after(args, lambda: _valid_cache_files(out / "cache")[0], min_done, timeout)}
    kept, damaged = _valid_cache_files(out / "cache")
    obs.update(kept=kept, damaged=damaged,
               tmp_leftovers=sorted(p.name for p in (out / "cache").glob(".*.tmp")) if (out / "cache").is_dir() else [])
    res = subprocess.run(args, capture_output=True, text=True, env=_env(), timeout=timeout)
    obs["rerun_rc"] = res.returncode
    if res.returncode == 0:
        summary = json.loads(res.stdout)
        obs.update(rerun_cases=summary["cases"], rerun_cached=summary["cases_cached"])
    else:
        obs["rerun_stderr"] = res.stderr.strip()[-600:]
    return obs


SMALL_SPEC = """
[study]
name = "interrupt"
base = "paper"
schemes = ["proposed", "fhf-adaptive"]
modes = ["non-colluding", "colluding"]
methods = ["reference"]

[solver]
max_iterations = 6

[grid]
"mission.duration_s" = [42.0, 45.0]
"mission.slot_s" = [1.0]

[topologies]
count = 3
seed = 3
region_m = [[-300.0, 300.0], [0.0, 600.0]]
receivers = 3
eavesdroppers = 2
min_separation_m = 40.0
"""


def interrupt_sweep(tmp: Path, *, jobs: int = 2, min_done: int = 3, timeout: float = 240,
                    spec_text: str = SMALL_SPEC) -> dict[str, Any]:
    """Start ``sweep SPEC --store X``, SIGINT once ``min_done`` rows are committed, check, rerun."""
    from uav_secrecy.studies.store import Store

    tmp.mkdir(parents=True, exist_ok=True)
    spec = tmp / "interrupt.toml"
    spec.write_text(spec_text, encoding="utf-8")
    store = tmp / "interrupt.sqlite"
    args = [*console_script(), "sweep", str(spec), "--store", str(store), "--jobs", str(jobs), "--no-progress"]
    obs: dict[str, Any] = {"command": "sweep (%s) --jobs %d" % (spec.name, jobs),
                           **_interrupt_after(args, lambda: store_rows(store), min_done, timeout)}
    bad_rows = []
    with Store(store, create=False) as st:
        rows = list(st.rows(arrays=True))
    for r in rows:
        if r["status"] != "ok" or not math.isfinite(r["average_secrecy_rate_bps_hz"] or float("nan")) \
                or r["trajectory_m"] is None or r["trajectory_m"].shape != (r["slots"], 3):
            bad_rows.append(r["case_key"])
    obs.update(kept=len(rows), bad_rows=bad_rows)
    res = subprocess.run([*args, "--json"], capture_output=True, text=True, env=_env(), timeout=timeout)
    obs["rerun_rc"] = res.returncode
    if res.returncode == 0:
        rep = json.loads(res.stdout)
        obs.update(rerun_total=rep["total"], rerun_skipped=rep["skipped"], rerun_ran=rep["ran"],
                   rerun_ok=rep["ok"])
        obs["final_rows"] = store_rows(store)
    else:
        obs["rerun_stderr"] = res.stderr.strip()[-600:]
    return obs


def _check_interrupt(obs: dict[str, Any]) -> None:
    assert obs["rc"] is not None, ("did not exit within 60 s of SIGINT", obs)
    assert obs["rc"] in (130, 0), obs
    assert "Traceback" not in obs["stderr"], obs["stderr"]
    if obs["rc"] == 130:
        lines = [ln for ln in obs["stderr"].splitlines() if ln.strip()]
        assert lines and lines[-1] == "error: interrupted", obs["stderr"]
    assert obs["kept"] >= obs["seen_before_sigint"], obs  # nothing finished was lost
    assert obs["rerun_rc"] == 0, obs


def test_ctrl_c_reproduce_keeps_finished_cases(tmp_path):
    obs = interrupt_reproduce(tmp_path / "repro")
    _check_interrupt(obs)
    assert not obs["damaged"] and not obs["tmp_leftovers"], obs
    assert obs["rerun_cached"] >= obs["kept"] >= 4, obs
    assert obs["rerun_cached"] < obs["rerun_cases"] or obs["finished_before_sigint"], obs
    if obs["rc"] == 130:  # says what was kept and how to resume, with the true count
        cache = tmp_path / "repro" / "cache"
        expected = (f"interrupted: {obs['kept']} of {obs['rerun_cases']} cases are cached in {cache}; "
                    "rerun the same command to resume")
        assert expected in obs["stderr"], obs["stderr"]


HANG_MODULE = """
import os, time

def run(case):
    if case.kind == "hang":  # a case that never finishes by itself
        with open(os.path.join(os.environ["HANG_DIR"], "worker-%d.pid" % os.getpid()), "w") as fh:
            fh.write(str(os.getpid()))
        time.sleep(3600)
    return {"kind": case.kind, "value": 1.0}
"""

HANG_SCRIPT = """
import os, sys
sys.path.insert(0, os.environ["HANG_DIR"])
import hangkind
from uav_secrecy import load_scenario
from uav_secrecy.experiments.cases import Case, CaseCache, CasesInterrupted, run_cases

sc = load_scenario("paper")
cases = [Case.make("hang", sc, i=0), Case.make("quick", sc, i=1), Case.make("hang", sc, i=2)]
try:
    run_cases(cases, CaseCache(os.path.join(os.environ["HANG_DIR"], "cache")), jobs=2, runner=hangkind.run)
except CasesInterrupted as exc:
    print("interrupted", exc.cached, exc.total, flush=True)
    sys.exit(130)
"""


def _pid_gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    try:  # a zombie (terminated, not yet reaped by init) counts as gone
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split(") ")[-1].startswith("Z")
    except OSError:
        return True
    return False


def test_ctrl_c_terminates_running_cases(tmp_path):
    """Ctrl-C must not wait for the running cases (here: cases that never end). The
    parent exits soon after SIGINT, its workers are terminated, the finished case stays cached."""
    (tmp_path / "hangkind.py").write_text(HANG_MODULE)
    (tmp_path / "script.py").write_text(HANG_SCRIPT)
    env = dict(_env(), HANG_DIR=str(tmp_path))
    import sys

    proc = subprocess.Popen([sys.executable, str(tmp_path / "script.py")], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, start_new_session=True,
                            preexec_fn=_default_sigint)
    deadline = time.monotonic() + 300
    # events: the quick case is cached and both hanging workers have started
    while time.monotonic() < deadline and proc.poll() is None:
        if _valid_cache_files(tmp_path / "cache")[0] >= 1 and len(list(tmp_path.glob("worker-*.pid"))) >= 1:
            break
        time.sleep(0.05)
    assert proc.poll() is None, proc.communicate()
    pids = [int(p.read_text()) for p in tmp_path.glob("worker-*.pid")]
    _sigint_group(proc)
    rc, out, err = _wait(proc, 60)  # generous: the fix exits within a second or two
    assert rc == 130, (rc, out, err)
    assert out.strip() == "interrupted 1 3", (out, err)
    assert "Traceback" not in err, err
    gone_by = time.monotonic() + 30
    while time.monotonic() < gone_by and not all(_pid_gone(p) for p in pids):
        time.sleep(0.1)
    assert all(_pid_gone(p) for p in pids), pids


def test_ctrl_c_sweep_keeps_finished_rows(tmp_path):
    obs = interrupt_sweep(tmp_path / "sweep")
    _check_interrupt(obs)
    assert not obs["bad_rows"], obs
    assert obs["rerun_skipped"] >= obs["kept"] >= 3, obs
    assert obs["rerun_ok"] == obs["rerun_ran"] and obs["final_rows"] == obs["rerun_total"], obs
