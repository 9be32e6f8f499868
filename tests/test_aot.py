"""Ahead-of-time compiled kernels (issue #13's cold start): the compiled copies give bit-identical results to
numba's JIT on every kernel call of real solves, their signatures are the ones the solver calls them with, a
stale module is never loaded, and a CLI solve (with or without its certificate) with the compiled module does
not import numba."""

from __future__ import annotations

import importlib.util
import json
import os
import re
import shutil
import subprocess
import sys

import numpy as np
import pytest

from uav_secrecy import aot, load_scenario
from uav_secrecy.mobile import solve_mobile

from conftest import ROOT


@pytest.fixture(scope="module")
def compiled(tmp_path_factory):
    """The package's compiled module when it is current (``make`` builds it), else one built for the test."""
    mod = aot.compiled_module()
    if mod is not None:
        return mod
    if shutil.which("cc") is None and shutil.which("gcc") is None:
        pytest.skip("no C compiler: the compiled kernels cannot be built here (numba's JIT is used)")
    out = tmp_path_factory.mktemp("aot")
    try:
        path = aot.build(out)
    except Exception as exc:  # e.g. no Python headers: the package then runs on numba's JIT, as make allows
        pytest.skip(f"the compiled kernels cannot be built here ({type(exc).__name__}: {exc})")
    spec = importlib.util.spec_from_file_location(aot.module_name(aot.source_digest()), path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _copy(x):
    return x.copy() if isinstance(x, np.ndarray) else x


class _Recorder(aot._Kernels):
    """Kernel namespace that calls numba's JIT and records each call's arguments before and after, and its
    result (the first ``limit`` calls per kernel)."""

    def __init__(self, module, log, limit=25):
        super().__init__(module)
        self._log, self._limit = log, limit

    def __getattr__(self, function):
        if function.startswith("__"):
            raise AttributeError(function)
        jit = aot._jit(self._module, function)
        count = [0]

        def call(*args):
            before = [_copy(a) for a in args]
            out = jit(*args)
            if count[0] < self._limit:
                count[0] += 1
                self._log.append((self._module, function, before, [_copy(a) for a in args], _copy(out)))
            return out

        setattr(self, function, call)
        return call


def _same(x, y) -> bool:
    if isinstance(x, tuple):
        return isinstance(y, tuple) and len(x) == len(y) and all(_same(a, b) for a, b in zip(x, y))
    if isinstance(x, np.ndarray):
        return isinstance(y, np.ndarray) and x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes()
    return type(x) is type(y) and (x == y or (x != x and y != y))


def _scenarios():
    """The preset in both modes, the 2D scheme and fly-hover-fly, a robust problem, a random topology, an energy budget
    and the endpoint form."""
    paper = load_scenario("paper")
    robust = paper.with_overrides({"nodes.eavesdropper_uncertainty_m": 20.0, "nodes.receiver_uncertainty_m": 10.0})
    topo = paper.with_overrides({"nodes.receivers": [[120.0, -40.0], [150.0, 30.0], [-60.0, 90.0]],
                                 "nodes.eavesdroppers": [[-20.0, -10.0], [200.0, 160.0]]})
    return [(paper, "non-colluding", 45.0, "proposed"), (paper, "colluding", 80.0, "proposed"),
            (paper, "colluding", 50.0, "2d"), (paper, "non-colluding", 60.0, "fhf-adaptive"),
            (robust, "colluding", 60.0, "proposed"), (topo, "non-colluding", 70.0, "proposed"),
            (paper.with_overrides({"mission.energy_budget_j": 11000.0}), "colluding", 50.0, "proposed"),
            (paper.with_overrides({"mission.final_waypoint_at_end": True}), "non-colluding", 41.0, "proposed")]


def _bounds(upper_bound):
    """Certificates that reach every level kernel: the union-window and the per-slot rewards (T = 41 s), DP
    steps split by altitude layers, chains, a 2D problem and a robust one (small deterministic budgets)."""
    for sc, mode, T, scheme in _scenarios()[:3] + _scenarios()[4:5]:
        upper_bound(sc, mode=mode, duration_s=T, scheme=scheme, tolerance=0.0, work_limit=6e7)
    upper_bound(load_scenario("paper"), duration_s=41.0, tolerance=0.0, work_limit=3e7)


def test_compiled_kernels_are_bit_identical_to_numba(compiled, monkeypatch):
    import uav_secrecy.bounds.chains as chains
    import uav_secrecy.bounds.dp as dp
    import uav_secrecy.bounds.incumbents as incumbents
    import uav_secrecy.power as power
    import uav_secrecy.trajectory.fast as fast
    from uav_secrecy.bounds import upper_bound

    log: list = []
    monkeypatch.setattr(power, "_kernels", _Recorder("uav_secrecy.power_kernels", log))
    monkeypatch.setattr(fast, "_k", _Recorder("uav_secrecy.trajectory.fast_kernels", log))
    monkeypatch.setattr(fast, "_ipm", _Recorder("uav_secrecy.trajectory.fast_ipm", log))
    for sc, mode, T, scheme in _scenarios():
        solve_mobile(sc, mode=mode, duration_s=T, scheme=scheme, init="fhf", max_iterations=6)
    bound_kernels = _Recorder("uav_secrecy.bounds.kernels", log)
    monkeypatch.setattr(dp, "_k", bound_kernels)
    monkeypatch.setattr(chains, "_k", bound_kernels)
    monkeypatch.setattr(incumbents, "_rewards", _Recorder("uav_secrecy.bounds.rewards", log))
    # two threads' worth of splits (DP steps by layers, reward rows), run one after the other so that each
    # recorded call sees exactly the arrays it wrote
    monkeypatch.setenv("NUMBA_NUM_THREADS", "2")
    serial = lambda calls: [c() for c in calls]  # noqa: E731
    monkeypatch.setattr(dp, "run_all", serial)
    monkeypatch.setattr(chains, "run_all", serial)
    _bounds(upper_bound)
    called = {(m, f) for m, f, *_ in log}
    assert called == {(m, f) for m, f, *_ in aot.EXPORTS}, "every exported kernel is exercised, and only those"
    for module, function, before, after, out in log:
        fn = getattr(compiled, aot._export_name(module, function))
        args = [_copy(a) for a in before]
        got = fn(*args)
        assert _same(got, out), f"{module}.{function}: result differs from numba's JIT"
        for i, (a, b) in enumerate(zip(args, after)):
            assert _same(a, b), f"{module}.{function}: argument {i} written differently"


def test_exported_signatures_are_the_solver_calls():
    """In a JIT-only process (``UAV_SECRECY_AOT=0``), the signatures numba compiles for the exported kernels
    during solves and certificates are exactly the compiled ones (else the compiled copy would be bypassed)."""
    code = """
import json, sys
from numba.core import sigutils
from uav_secrecy import aot, load_scenario
from uav_secrecy.mobile import solve_mobile
from uav_secrecy.bounds import upper_bound
from test_aot import _bounds, _scenarios
for sc, mode, T, scheme in _scenarios():
    solve_mobile(sc, mode=mode, duration_s=T, scheme=scheme, init="fhf", max_iterations=4)
_bounds(upper_bound)
out = {}
for module, function, ret, types in aot.EXPORTS:
    seen = [tuple(str(t) for t in s) for s in aot._jit(module, function).signatures]
    args, _ = sigutils.normalize_signature(aot.signature(ret, types))
    out[f"{module}.{function}"] = [seen, [str(t) for t in args]]
print(json.dumps(out))
"""
    env = dict(os.environ, UAV_SECRECY_AOT="0", PYTHONPATH=str(ROOT / "tests"), NUMBA_NUM_THREADS="2")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=ROOT,
                         timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    for name, (seen, declared) in json.loads(res.stdout).items():
        assert seen == [declared], f"{name}: the solver calls {seen}, compiled for {declared}"


def test_stale_sources_are_never_loaded(tmp_path, monkeypatch):
    src = ROOT / "src" / "uav_secrecy"
    for rel in aot.SOURCES:
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(src / rel, tmp_path / rel)
    assert aot.source_digest(tmp_path) == aot.source_digest()
    with open(tmp_path / "trajectory" / "fast_ipm.py", "a") as fh:
        fh.write("\n# an edit\n")
    assert aot.source_digest(tmp_path) != aot.source_digest()
    # the switch: with UAV_SECRECY_AOT=0 nothing compiled is loaded
    monkeypatch.setenv("UAV_SECRECY_AOT", "0")
    aot.compiled_module.cache_clear()
    try:
        assert aot.compiled_module() is None
        fn = aot.kernels("uav_secrecy.power_kernels")._total_power
        assert type(fn).__name__ == "CPUDispatcher"
    finally:
        monkeypatch.delenv("UAV_SECRECY_AOT")
        aot.compiled_module.cache_clear()


def test_arguments_outside_the_signature_go_to_numba(compiled, monkeypatch):
    monkeypatch.setattr(aot, "compiled_module", lambda: compiled)
    ks = aot.kernels("uav_secrecy.power_kernels")
    a, b = np.array([4.0, 2.0, 0.5]), np.array([1.0, 0.5, 1.0])
    want = aot._jit("uav_secrecy.power_kernels", "_total_power")(a, b, 0.4, 4.0)
    assert ks._total_power(a, b, 0.4, 4.0) == want
    # a strided view is not the compiled C-contiguous layout: numba handles it, with the same value
    a2, b2 = np.repeat(a, 2)[::2], np.repeat(b, 2)[::2]
    assert ks._total_power(a2, b2, 0.4, 4.0) == want
    # integer gains are another dtype than the compiled float64 one: numba again
    assert ks._total_power(np.array([4, 2, 0]), np.array([1, 0, 1]), 0.4, 4.0) == aot._jit(
        "uav_secrecy.power_kernels", "_total_power")(np.array([4.0, 2.0, 0.0]), np.array([1.0, 0.0, 1.0]), 0.4, 4.0)


@pytest.mark.skipif(aot.compiled_module() is None, reason="compiled kernels not built (python -m uav_secrecy.aot)")
@pytest.mark.parametrize("bound", [["--no-bound"], ["--work-limit", "1e8"]], ids=["plan", "certified"])
def test_cli_solve_without_numba_matches_jit(bound):
    """With the compiled module, a CLI solve (and its certificate) neither imports numba nor changes a digit of
    the result."""
    argv = ["uav-secrecy", "mobile", "paper", "--json", "--duration", "60"] + bound
    code = (f"import sys, runpy; sys.argv = {argv!r};\ntry:\n    runpy.run_module('uav_secrecy.cli', run_name='__main__')\n"
            "except SystemExit:\n    pass\nprint('NUMBA' if 'numba' in sys.modules else 'NO-NUMBA', file=sys.stderr)")
    outs = {}
    for flag in ("1", "0"):
        env = dict(os.environ, UAV_SECRECY_AOT=flag, MPLBACKEND="Agg")
        res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=600)
        assert res.returncode == 0, res.stderr[-2000:]
        assert res.stderr.strip().endswith("NO-NUMBA" if flag == "1" else "NUMBA")
        d = json.loads(res.stdout)
        for key in ("solve_time_s", "wall_time_s", "bound_time_s"):
            d.pop(key, None)
        outs[flag] = d
    assert outs["1"] == outs["0"]
    if bound[0] != "--no-bound":
        assert outs["1"]["upper_bound_bps_hz"] >= outs["1"]["average_secrecy_rate_bps_hz"]


def test_makefile_rebuilds_the_module_when_any_kernel_source_changes():
    """``make``'s prerequisites of the compiled module (``KERNELS``) are exactly aot.py and :data:`aot.SOURCES`:
    a kernel source missing there would leave a stale module (and the slower JIT) after an edit."""
    text = (ROOT / "Makefile").read_text().replace("\\\n", " ")
    line = next(ln for ln in text.splitlines() if ln.startswith("KERNELS"))
    inner = line.split("$(addprefix src/uav_secrecy/,", 1)[1].split(")", 1)[0]
    listed = set(inner.split())
    pkg = ROOT / "src" / "uav_secrecy"
    for pattern in re.findall(r"\$\(wildcard src/uav_secrecy/([^)]*)\)", line):   # e.g. channels/*.py
        listed |= {str(p.relative_to(pkg)) for p in pkg.glob(pattern)}
    assert listed == {"aot.py", *aot.SOURCES}
