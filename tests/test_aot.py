"""Compiled kernels: the ahead-of-time copies give bit-identical results to numba's JIT on every kernel call of
real solves, their signatures are the ones the solver calls them with, a stale module is never loaded, a CLI
solve (with or without its certificate) with the compiled module does not import numba, the package's build
puts the module into the wheel, and without it numba compiles before a time limit's clock starts, into a
user-writable cache."""

from __future__ import annotations

import importlib.util
import json
import os
import re
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest

from uav_secrecy import aot, load_scenario
from uav_secrecy.mobile import solve_mobile

from conftest import ROOT, console_script

NIGHTLY = os.environ.get("UAV_SECRECY_NIGHTLY") == "1"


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
    """Kernel namespace that calls numba's JIT and records the numba types of every call's arguments (in
    ``types``) and, for the first ``limit`` calls per kernel, its arguments before and after and its result
    (in ``log``)."""

    def __init__(self, module, log, types, limit=25):
        super().__init__(module)
        self._log, self._types, self._limit = log, types, limit

    def __getattr__(self, function):
        if function.startswith("__"):
            raise AttributeError(function)
        import numba

        jit = aot._jit(self._module, function)
        seen = self._types.setdefault((self._module, function), set())
        count = [0]

        def call(*args):
            seen.add(tuple(str(numba.typeof(a)) for a in args))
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
    """The preset in both modes, the 2D scheme and fly-hover-fly, a robust problem, a random topology, an energy budget,
    the endpoint form and a jammer (both modes; receivers that cancel it)."""
    paper = load_scenario("paper")
    jammer = load_scenario("paper-jammer")
    robust = paper.with_overrides({"nodes.eavesdropper_uncertainty_m": 20.0, "nodes.receiver_uncertainty_m": 10.0})
    topo = paper.with_overrides({"nodes.receivers": [[120.0, -40.0], [150.0, 30.0], [-60.0, 90.0]],
                                 "nodes.eavesdroppers": [[-20.0, -10.0], [200.0, 160.0]]})
    return [(paper, "non-colluding", 45.0, "proposed"), (paper, "colluding", 80.0, "proposed"),
            (paper, "colluding", 50.0, "2d"), (paper, "non-colluding", 60.0, "fhf-adaptive"),
            (robust, "colluding", 60.0, "proposed"), (topo, "non-colluding", 70.0, "proposed"),
            (paper.with_overrides({"mission.energy_budget_j": 11000.0}), "colluding", 50.0, "proposed"),
            (paper.with_overrides({"mission.final_waypoint_at_end": True}), "non-colluding", 41.0, "proposed"),
            (jammer, "non-colluding", 50.0, "proposed"), (jammer, "colluding", 50.0, "proposed"),
            (jammer.with_overrides({"jammer.receivers_cancel_jamming": True}), "colluding", 50.0, "jammer-straight")]


def _bounds(upper_bound):
    """Certificates that reach every level kernel: the union-window and the per-slot rewards (T = 41 s), DP
    steps split by altitude layers, chains, a 2D problem and a robust one (small deterministic budgets)."""
    for sc, mode, T, scheme in _scenarios()[:3] + _scenarios()[4:5]:
        upper_bound(sc, mode=mode, duration_s=T, scheme=scheme, tolerance=0.0, work_limit=6e7)
    upper_bound(load_scenario("paper"), duration_s=41.0, tolerance=0.0, work_limit=3e7)


@pytest.fixture(scope="module")
def recorded():
    """Every exported kernel's calls during :func:`_scenarios`' solves and :func:`_bounds`' certificates, on
    numba's JIT: ``(log, types)`` of :class:`_Recorder`."""
    import uav_secrecy.bounds.chains as chains
    import uav_secrecy.bounds.dp as dp
    import uav_secrecy.bounds.incumbents as incumbents
    import uav_secrecy.power as power
    import uav_secrecy.trajectory.fast as fast
    from uav_secrecy.bounds import upper_bound

    log: list = []
    types: dict = {}
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(power, "_kernels", _Recorder("uav_secrecy.power_kernels", log, types))
        mp.setattr(fast, "_k", _Recorder("uav_secrecy.trajectory.fast_kernels", log, types))
        mp.setattr(fast, "_ipm", _Recorder("uav_secrecy.trajectory.fast_ipm", log, types))
        for sc, mode, T, scheme in _scenarios():
            solve_mobile(sc, mode=mode, duration_s=T, scheme=scheme, init="fhf", max_iterations=6)
        bound_kernels = _Recorder("uav_secrecy.bounds.kernels", log, types)
        mp.setattr(dp, "_k", bound_kernels)
        mp.setattr(chains, "_k", bound_kernels)
        mp.setattr(incumbents, "_rewards", _Recorder("uav_secrecy.bounds.rewards", log, types))
        # two threads' worth of splits (DP steps by layers, reward rows), run one after the other so that each
        # recorded call sees exactly the arrays it wrote
        mp.setenv("NUMBA_NUM_THREADS", "2")
        serial = lambda calls: [c() for c in calls]  # noqa: E731
        mp.setattr(dp, "run_all", serial)
        mp.setattr(chains, "run_all", serial)
        _bounds(upper_bound)
    return log, types


def test_compiled_kernels_are_bit_identical_to_numba(compiled, recorded):
    log, _ = recorded
    called = {(m, f) for m, f, *_ in log}
    assert called == {(m, f) for m, f, *_ in aot.EXPORTS}, "every exported kernel is exercised, and only those"
    for module, function, before, after, out in log:
        fn = getattr(compiled, aot._export_name(module, function))
        args = [_copy(a) for a in before]
        got = fn(*args)
        assert _same(got, out), f"{module}.{function}: result differs from numba's JIT"
        for i, (a, b) in enumerate(zip(args, after)):
            assert _same(a, b), f"{module}.{function}: argument {i} written differently"


def test_exported_signatures_are_the_solver_calls(recorded):
    """Every call of an exported kernel during solves and certificates has exactly the compiled argument types
    (else the compiled copy would be bypassed for numba)."""
    from numba.core import sigutils

    _, types = recorded
    for module, function, ret, args in aot.EXPORTS:
        declared = tuple(str(t) for t in sigutils.normalize_signature(aot.signature(ret, args))[0])
        assert types[module, function] == {declared}, f"{module}.{function}: compiled for {declared}"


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
        for key in ("solve_time_s", "wall_time_s", "bound_time_s", "compile_time_s"):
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


class _SlowDispatcher:
    """Stands in for a numba dispatcher whose ``compile`` takes ``seconds`` (a cold cache)."""

    def __init__(self, seconds, log):
        self.seconds, self.log = seconds, log

    def compile(self, sig):
        self.log.append(sig)
        time.sleep(self.seconds)


@pytest.mark.parametrize("seconds,notice", [(0.4, True), (0.0, False)], ids=["compiling", "cached"])
def test_prepare_compiles_every_export_once_and_says_so_only_while_compiling(monkeypatch, capsys, seconds, notice):
    log: list = []
    monkeypatch.setattr(aot, "compiled_module", lambda: None)
    monkeypatch.setattr(aot, "_prepared", False)
    monkeypatch.setattr(aot, "NOTICE_AFTER_S", 0.1)
    monkeypatch.setattr(aot, "_jit", lambda module, function: _SlowDispatcher(seconds / len(aot.EXPORTS), log))
    took = aot.prepare()
    assert log == [aot.signature(ret, args) for _, _, ret, args in aot.EXPORTS]
    assert took >= seconds
    line = f"uav-secrecy: compiling kernels, first run only, about {aot.COMPILE_ESTIMATE_S} s\n"
    assert capsys.readouterr().err == (line if notice else "")
    assert aot.prepare() < 0.05 and len(log) == len(aot.EXPORTS), "a second call compiles nothing"


@pytest.mark.parametrize("cache", ["user", pytest.param("empty", marks=pytest.mark.skipif(
    not NIGHTLY, reason="nightly: numba compiles every kernel cold (about a minute and a half)"))])
def test_time_limit_is_the_certificates_own_without_the_compiled_module(tmp_path, cache):
    """On numba's JIT (no compiled module), even with an empty cache, ``--time-limit`` bounds the certificate's
    work: compilation runs before its clock and is reported apart, as ``compile_time_s``."""
    env = dict(os.environ, UAV_SECRECY_AOT="0", MPLBACKEND="Agg")
    if cache == "empty":
        env["NUMBA_CACHE_DIR"] = str(tmp_path / "numba")
    limit = 2.0
    res = subprocess.run([*console_script(), "bound", "paper", "--time-limit", str(limit), "--json"],
                         capture_output=True, text=True, env=env, timeout=900)
    assert res.returncode == 0, res.stderr[-2000:]
    out = json.loads(res.stdout)
    assert out["wall_time_s"] <= max(1.1 * limit, limit + 1.0)
    assert out["compile_time_s"] > 0 and out["upper_bound_bps_hz"] >= out["plan_rate_bps_hz"]
    if cache == "empty":
        assert "compiling kernels, first run only" in res.stderr and out["compile_time_s"] > 5


def test_numba_cache_goes_to_a_user_writable_directory(tmp_path):
    """``import uav_secrecy`` points numba's cache at the platform's user cache directory (not the installed
    package) unless ``NUMBA_CACHE_DIR`` is set, also when numba was imported first; kernels are cached there."""
    code = ("import sys, os\nif sys.argv[1] == 'numba-first':\n    import numba\nimport uav_secrecy, numba\n"
            "from uav_secrecy.power_kernels import _total_power\nimport numpy as np\n"
            "_total_power(np.ones(2), np.zeros(2), 0.5, 4.0)\n"
            "print(os.environ['NUMBA_CACHE_DIR'], numba.config.CACHE_DIR, sep='\\n')")
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["XDG_CACHE_HOME"] = str(tmp_path / "xdg")
    want = tmp_path / "xdg" / "uav-secrecy" / "numba"
    for order in ("package-first", "numba-first"):
        res = subprocess.run([sys.executable, "-c", code, order], capture_output=True, text=True, env=env, timeout=300)
        assert res.returncode == 0, res.stderr[-2000:]
        assert res.stdout.split() == [str(want)] * 2, order
    assert any(want.rglob("*power_kernels*.nbi")), "the kernel's cache index is in the user cache directory"
    mine = str(tmp_path / "mine")
    res = subprocess.run([sys.executable, "-c", code, "package-first"], capture_output=True, text=True,
                         env=dict(env, NUMBA_CACHE_DIR=mine), timeout=300)
    assert res.returncode == 0 and res.stdout.split() == [mine] * 2, res.stderr[-2000:]


@pytest.mark.skipif(not NIGHTLY, reason="nightly: builds a wheel (its build requirements from the package index), "
                                         "compiling every kernel (about a minute and a half)")
def test_pip_wheel_holds_the_compiled_module(tmp_path):
    """``pip wheel`` runs the build hook (setup.py): the wheel is tagged for this platform and holds the compiled
    module of the current sources, and none of numba's cache files."""
    import zipfile

    src = tmp_path / "src"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(".venv", ".git", "build", "*.egg-info", "_aot_kernels_*",
                                                              "__pycache__", "reproduction", ".hypothesis"))
    # as a user would: pip installs the build requirements of pyproject.toml into an isolated environment
    res = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-w", str(tmp_path / "dist"), str(src)],
                         capture_output=True, text=True, timeout=1800)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    (wheel,) = (tmp_path / "dist").glob("*.whl")
    assert not wheel.name.endswith("-none-any.whl"), wheel.name
    names = zipfile.ZipFile(wheel).namelist()
    assert any(n.startswith(f"uav_secrecy/{aot.module_name(aot.source_digest())}.") for n in names), names
    assert not [n for n in names if n.endswith((".nbi", ".nbc"))]
