"""Ahead-of-time compiled kernels: a mobile solve and its certificate without numba at start-up.

The fast solver's kernels (the power step, :mod:`uav_secrecy.power_kernels`; the SCA surrogate and its
interior-point method, :mod:`uav_secrecy.trajectory.fast_kernels` and :mod:`~uav_secrecy.trajectory.fast_ipm`)
and the certificate's level kernels (:mod:`uav_secrecy.bounds.kernels`, :mod:`uav_secrecy.bounds.rewards`)
are numba functions. Loading them from numba's on-disk cache still costs every new process the import of
numba and its first dispatch (which loads numba's typing and lowering registries), many times a solve.
:func:`build` compiles the exported kernels ahead of time with numba's ``pycc`` into one extension module
next to this file; the package's build (``setup.py``: ``pip install``, ``pip wheel``, and ``make`` through
its editable install) runs it, and ``python -m uav_secrecy.aot`` runs it by hand. The module's name carries
a digest of the kernel sources (:data:`SOURCES`), so a module built from other sources is never loaded:
after an edit the kernels fall back to numba until it is rebuilt. The wrappers release the GIL around the
compiled call (numba's ``nogil``), so the certificate's threads (:mod:`uav_secrecy.bounds.threads`) run the
compiled kernels side by side.

:func:`kernels` gives a namespace of one kernel module's functions: the compiled copy when the matching
module is built, numba's dispatcher (imported on first use) otherwise, or always with the environment
variable ``UAV_SECRECY_AOT=0``. Both are compiled by numba from the same Python source for this machine's CPU,
so their results are bit-identical (``tests/test_aot.py`` checks it on full solves). A call whose argument
types are not exactly the compiled signature (:data:`EXPORTS`; e.g. a strided array) goes to numba, as it
would without the compiled module: the compiled wrapper itself does not check array layouts.

Without the compiled module, :func:`prepare` has numba compile every export before a solve or a certificate
starts its clock (once: numba caches the machine code in a user-writable directory,
:func:`uav_secrecy.numba_cache.numba_cache_dir`), with a line on stderr while it compiles.

Example
-------
>>> from uav_secrecy.aot import kernels
>>> power = kernels("uav_secrecy.power_kernels")
>>> import numpy as np
>>> round(power._total_power(np.array([4.0, 2.0]), np.array([1.0, 0.5]), 0.5, 4.0), 5)
1.85458
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import os
import sys
import threading
import time
from pathlib import Path
from typing import Any, Callable

__all__ = ["EXPORTS", "SOURCES", "build", "compiled_module", "kernels", "module_name", "prepare", "signature",
           "source_digest"]

_PKG = Path(__file__).resolve().parent
_A1, _A2, _A3, _B1 = "f8[::1]", "f8[:,::1]", "f8[:,:,::1]", "b1[::1]"
_I1, _I2 = "i8[::1]", "i8[:,::1]"
_BK = "uav_secrecy.bounds.kernels"
#: a level's windows, offsets and active mask (``bounds.kernels``)
_LEVEL = (_I2, _I1, _B1)
#: grid origin, box side and height, fixed altitude
_GRID = ("f8", "f8", "f8", "f8", "f8", "b1")
#: receivers, eavesdroppers, colluding, the channel model's law record, nu, P_peak
_NODES = (_A2, _A2, "b1", _A1, "f8", "f8")

#: a jammer step's extra arrays in the fast kernels: node-row coefficients and constants, nodes, law, the receivers'
#: constant and numerators (``fast_kernels.constraints``)
_JAMMER_STEP = (_A2, _A2, _A2, _A1, _A1, _A2)
#: the jamming power step's slot data (gr, hr, ge, he), leak, colluding, grid and its values
_JAM = (_A2, _A2, _A2, _A2, "f8", "b1", _A1, _A2)

#: ``(module, function, return type, argument types)`` of every kernel compiled ahead of time, in numba's
#: notation: the kernels a mobile solve calls from Python (``tests/test_aot.py`` checks these against the
#: signatures numba compiles during solves)
EXPORTS: tuple[tuple[str, str, str, tuple[str, ...]], ...] = (
    ("uav_secrecy.power_kernels", "_slot_powers", "void", (_A1, _A1, "f8", "f8", _A1)),
    ("uav_secrecy.power_kernels", "_total_power", "f8", (_A1, _A1, "f8", "f8")),
    ("uav_secrecy.power_kernels", "_bisect_log_multiplier", "f8", (_A1, _A1, "f8", "f8", "f8", "f8")),
    # the jamming power step: signal SNRs and jamming INRs (gr, hr, ge, he), leak, colluding, grid, grid values
    ("uav_secrecy.power_kernels", "jamming_powers", "f8", ("f8", "f8") + _JAM + (_A1,)),
    ("uav_secrecy.power_kernels", "jamming_grid_values", "void", ("f8",) + _JAM),
    ("uav_secrecy.power_kernels", "jamming_rates", "f8", (_A1,) + _JAM[:6] + (_A1,)),
    ("uav_secrecy.power_kernels", "jamming_slope_bound", "f8", (_A2, _A2, _A2)),
    ("uav_secrecy.power_kernels", "jamming_bisect", "f8", ("f8",) * 4 + _JAM + (_A1, _A1)),
    ("uav_secrecy.trajectory.fast_kernels", "linearise", "i8",
     (_A2, _A1, _A1, _A2, _A2, "b1", _B1, _A1, _A2, _A1, _A2, _A3, _A2, _A2)),
    ("uav_secrecy.trajectory.fast_kernels", "surrogate_sum", "f8",
     (_A2, _A2, _B1, _A1, _A2, _A1, _A2, _A3, _A2, _A1, "b1", "i8", _A2, _A2)),
    ("uav_secrecy.trajectory.fast_kernels", "row_mask", _B1, (_I2, _A1, "i8", "i8", _B1, "i8", "b1", "b1")),
    ("uav_secrecy.trajectory.fast_kernels", "init_epigraph", "void", (_A2, _A2, _B1, _A2, _A3)),
    ("uav_secrecy.trajectory.fast_kernels", "init_node_epigraph", "void", (_A2, _B1, _A2, _A2, _A2, _A1)),
    ("uav_secrecy.trajectory.fast_kernels", "constraints", "b1",
     (_A2, _A1, _A2, _B1, "i8", _A2, _A3, _A1, _A1, _I2, _A1, _A2, _B1, _A1, _A2, _A2) + _JAMMER_STEP + (_A2,)),
    ("uav_secrecy.trajectory.fast_ipm", "ipm", "Tuple((f8[:,::1],f8[::1],i8,i8,f8,f8[::1]))",
     (_A2, _A1, _A2, _B1, _A1, _A2, _A2, _A3, _A2, _A1, "i8", _A1, _A1, _I2, _A1, _A2, _B1, _B1, "f8", "f8", "i8", _A2,
      _A1, "f8", _A2, _A2)),
    ("uav_secrecy.trajectory.fast_ipm", "max_violation", "f8", (_A2, _A1, _A1, _I2, _A1)),
    # the certificate's level kernels (``bounds.dp``, ``bounds.chains``) and Lagrangian values (``bounds.incumbents``)
    (_BK, "slot_masks", "void", _LEVEL + _GRID + (_A1, _A1, "f8", "i8", _A1, _A1, "i8", "i8")),
    (_BK, "union_mask", _B1, _LEVEL + ("i8",) * 6),
    (_BK, "box_rewards", "void", (_B1,) + ("i8",) * 6 + _GRID + ("f8",) + _NODES + ("f8", "i8", _A1, "i8", "i8")),
    (_BK, "gather", "void", _LEVEL + (_A1,) + ("i8",) * 5 + (_A1, "i8", "i8")),
    (_BK, "slot_masks_and_rewards", "void",
     _LEVEL + _GRID + (_A1, _A1, "f8", "i8", _A1, _A1) + _NODES + (_A2, _A1, "f8", "i8", "i8", "i8")),
    (_BK, "dp_pass", "void", _LEVEL + (_A1, _I1, "i8", "i8", "b1", _A1, _A1)),
    (_BK, "dp_slot", "void", _LEVEL + (_A1, _I1, "i8", "i8", "i8", "i8", _A1, _A1, "i8", "i8")),
    (_BK, "crop_windows", "i8", _LEVEL[:2] + (_B1, _B1, _I2)),
    (_BK, "split_windows", "void", _LEVEL[:2] + (_B1, _B1, _A1, _I2, "i8", "i8", _I1, _B1, _A1, "i8", "i8")),
    ("uav_secrecy.bounds.rewards", "phi_vec", _A1, (_A1, _A1, "f8", "f8")),
)
_EXPORTED = {(m, f): args for m, f, _, args in EXPORTS}


def signature(ret: str, args: tuple[str, ...]) -> str:
    """numba signature string of an export, e.g. ``"f8(f8[::1],f8)"``."""
    return f"{ret}({','.join(args)})"


#: source files (relative to the package) whose code the compiled module holds: the exported kernels and
#: every compiled function they call, the channel models' primitives included (every module of ``channels``)
SOURCES = ("power_kernels.py", "gains.py", "gains_jit.py", "trajectory/fast_kernels.py", "trajectory/fast_ipm.py",
           "trajectory/fast_layout.py",
           "bounds/kernels.py", "bounds/rewards.py",
           *sorted(str(p.relative_to(_PKG)) for p in (_PKG / "channels").glob("*.py")))


def source_digest(root: Path | None = None) -> str:
    """16 hex digits of SHA-256 over :data:`SOURCES` (under ``root``, default this package), the signatures
    (:data:`EXPORTS`) and the Python version: the compiled module's name, so that it is used only with the
    sources it was built from."""
    root = _PKG if root is None else Path(root)
    h = hashlib.sha256(f"{sys.version_info[0]}.{sys.version_info[1]} {EXPORTS!r}".encode())
    for rel in SOURCES:
        h.update(rel.encode())
        h.update((root / rel).read_bytes())
    return h.hexdigest()[:16]


def module_name(digest: str) -> str:
    """Name of the compiled module built from sources with this digest."""
    return f"_aot_kernels_{digest}"


def _export_name(module: str, function: str) -> str:
    return f"{module.rsplit('.', 1)[1]}__{function}"


@functools.lru_cache(maxsize=1)
def compiled_module() -> Any | None:
    """The compiled module of the current sources, or None: not built (``python -m uav_secrecy.aot``), built
    from other sources, unloadable, or disabled by ``UAV_SECRECY_AOT=0``."""
    if os.environ.get("UAV_SECRECY_AOT", "1").strip() == "0":
        return None
    try:
        return importlib.import_module(f"{__package__}.{module_name(source_digest())}")
    except (ImportError, OSError):
        return None


def _jit(module: str, function: str) -> Callable:
    return getattr(importlib.import_module(module), function)


def _argument_test(token: str) -> Callable[[Any], bool]:
    """Whether an argument has exactly the numba type ``token`` (``f8``, ``i8``, ``b1`` or a C-contiguous
    writeable array of one of them): the compiled wrapper does not check array layouts or dtypes."""
    import numpy as np

    base, _, dims = token.partition("[")
    if dims:
        dtype, ndim = np.dtype({"f8": np.float64, "i8": np.int64, "b1": np.bool_}[base]), dims.count(",") + 1
        return lambda a: (type(a) is np.ndarray and a.dtype == dtype and a.ndim == ndim
                          and a.flags.c_contiguous and a.flags.writeable)
    kinds = {"f8": (float, np.float64), "i8": (int, np.int64), "b1": (bool, np.bool_)}[base]
    return lambda a: type(a) in kinds


def _resolve(module: str, function: str) -> Callable:
    compiled = compiled_module()
    if compiled is None or (module, function) not in _EXPORTED:
        return _jit(module, function)
    fast = getattr(compiled, _export_name(module, function))
    tests = tuple(_argument_test(t) for t in _EXPORTED[module, function])

    def call(*args):
        if len(args) == len(tests) and all(t(a) for t, a in zip(tests, args)):
            return fast(*args)
        # other argument types (e.g. a strided view): numba dispatches them, as it would without this module
        return _jit(module, function)(*args)

    call.__name__ = call.__qualname__ = function
    call.__doc__ = f"Ahead-of-time compiled {module}.{function} (numba's dispatcher for other argument types)."
    return call


class _Kernels:
    """Attribute access to one kernel module's functions (resolved once, on first use)."""

    def __init__(self, module: str) -> None:
        self._module = module

    def __getattr__(self, function: str) -> Callable:
        if function.startswith("__"):
            raise AttributeError(function)
        fn = _resolve(self._module, function)
        setattr(self, function, fn)
        return fn

    def __repr__(self) -> str:
        return f"kernels({self._module!r})"


def kernels(module: str) -> _Kernels:
    """Namespace of the compiled functions of ``module`` (e.g. ``"uav_secrecy.power_kernels"``): each attribute
    is the ahead-of-time compiled copy when built and current, else numba's dispatcher (importing ``module``
    only then)."""
    return _Kernels(module)


#: what the stderr line of :func:`prepare` quotes: about how long numba takes to compile every export without
#: its cache on a 2-core machine (``benchmarks/bench_startup.py --cold``, in docs/performance.md)
COMPILE_ESTIMATE_S = 80
#: :func:`prepare` prints its line when compiling has taken this long (loading numba's cache takes less)
NOTICE_AFTER_S = 1.0
_prepared = False
_prepare_lock = threading.Lock()


def _compiling_notice() -> None:
    print(f"uav-secrecy: compiling kernels, first run only, about {COMPILE_ESTIMATE_S} s", file=sys.stderr, flush=True)


def prepare() -> float:
    """Make every kernel of :data:`EXPORTS` callable without compiling, so that compilation never runs on a
    solve's or a certificate's clock; returns the seconds it took. With the compiled module this only loads it;
    without it numba compiles each exported signature or loads it from its cache, and when that takes more than
    :data:`NOTICE_AFTER_S` (a cold cache: an install without a C compiler, an edited kernel) one line on stderr
    says so while it runs. Later calls return at once."""
    global _prepared
    t0 = time.perf_counter()
    with _prepare_lock:
        if _prepared or compiled_module() is not None:
            _prepared = True
            return time.perf_counter() - t0
        import numba  # noqa: F401 - importing numba is not compiling: the notice's clock starts after it

        notice = threading.Timer(NOTICE_AFTER_S, _compiling_notice)
        notice.daemon = True
        notice.start()
        try:
            for module, function, ret, args in EXPORTS:
                _jit(module, function).compile(signature(ret, args))
        finally:
            notice.cancel()
        _prepared = True
    return time.perf_counter() - t0


def build(output_dir: Path | str | None = None, *, verbose: bool = False, force: bool = False) -> Path:
    """Compile :data:`EXPORTS` ahead of time into ``output_dir`` (default: this package), removing modules
    built there from other sources; returns the extension's path. A module of the current sources already
    there is kept (``force``: rebuilt). Needs a C compiler (numba's ``pycc``)."""
    out = _PKG if output_dir is None else Path(output_dir)
    name = module_name(source_digest())
    current = sorted(out.glob(f"{name}.*"))
    if current and not force:
        return current[0]
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # pycc is "pending deprecation" (docs/architecture.md); it builds this
        from numba.pycc import CC
        from numba.pycc import compiler as pycc_compiler

    out.mkdir(parents=True, exist_ok=True)
    cc = CC(name)
    cc.output_dir = str(out)
    cc.target_cpu = "host"  # as numba's JIT: the same code, hence bit-identical results
    cc.verbose = verbose
    for module, function, ret, args in EXPORTS:
        cc.export(_export_name(module, function), signature(ret, args))(_jit(module, function).py_func)
    # pycc compiles every export with the default flags; the kernels use NumPy's error model (inf/nan,
    # no ZeroDivisionError), which the power kernels are indifferent to (they divide nothing themselves)
    base_flags = pycc_compiler.Flags

    def flags():
        f = base_flags()
        f.error_model = "numpy"
        # as numba's nogil=True: the wrappers release the GIL around the compiled call (the kernels touch no
        # Python object), so the certificate's threads (bounds.threads) run compiled kernels side by side
        f.release_gil = True
        return f

    pycc_compiler.Flags = flags
    try:
        cc.compile()
    finally:
        pycc_compiler.Flags = base_flags
    path = next(out.glob(f"{name}.*"))
    for old in out.glob("_aot_kernels_*"):
        if not old.name.startswith(name):
            old.unlink()
    return path


def main(argv: list[str] | None = None) -> int:
    """``python -m uav_secrecy.aot [--output-dir DIR] [--force]``: build the compiled kernels unless a module of
    the current sources is there; exit status 1 when they cannot be built (numba's JIT is then used)."""
    import argparse

    ap = argparse.ArgumentParser(prog="python -m uav_secrecy.aot", description=main.__doc__)
    ap.add_argument("--output-dir", type=Path, default=None, help="where to build (default: the package)")
    ap.add_argument("--force", action="store_true", help="rebuild even when the current module is there")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    try:
        path = build(args.output_dir, force=args.force)
    except Exception as exc:  # no C compiler, an unsupported platform: numba's JIT still works
        print(f"uav_secrecy.aot: not built ({type(exc).__name__}: {' '.join(str(exc).split())[:300]}); the "
              "kernels will use numba's JIT (same results; compiled on first use, then loaded from numba's "
              "cache at every process start)", file=sys.stderr)
        return 1
    print(f"uav_secrecy.aot: {path} ({time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
