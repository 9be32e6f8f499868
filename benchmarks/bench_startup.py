"""Process times of the CLI: start-up, and the first run without the compiled kernels.

Each command runs as a fresh process ``--repeats`` times after one warm-up (warm disk and numba caches);
the median wall time is printed. The mobile solve runs with the ahead-of-time compiled kernels (built by the
package's install, or ``python -m uav_secrecy.aot``; the last lines say whether they are current) and, as a
second row, with ``UAV_SECRECY_AOT=0`` (numba's JIT from its cache). With ``--old-src DIR`` (the ``src``
folder of another checkout, e.g. ``git worktree add /tmp/old <commit>``) every command also runs against
that code, alternating with the current one, and the table shows both medians and the median of the
paired ratios. ``--cold N`` adds N runs of ``uav-secrecy bound paper --time-limit 5 --json`` on numba's JIT
with an empty numba cache (a first run without the compiled module): the process time, the compilation
before the certificate's clock (``compile_time_s``), the certificate's own time and its gap.

    .venv/bin/python benchmarks/bench_startup.py [--repeats 5] [--old-src /tmp/old/src] [--cold 2]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
MOBILE = ["-m", "uav_secrecy.cli", "mobile", "paper", "--no-bound", "--json"]
#: (label, python arguments, extra environment)
COMMANDS = [
    ("uav-secrecy --help", ["-m", "uav_secrecy.cli", "--help"], {}),
    ("uav-secrecy mobile paper --no-bound --json", MOBILE, {}),
    ("  the same with UAV_SECRECY_AOT=0 (numba JIT)", MOBILE, {"UAV_SECRECY_AOT": "0"}),
    ("uav-secrecy mobile paper --json", ["-m", "uav_secrecy.cli", "mobile", "paper", "--json"], {}),   # certified
    ("uav-secrecy static paper --json", ["-m", "uav_secrecy.cli", "static", "paper", "--json"], {}),
    ("python -c 'import uav_secrecy.mobile'", ["-c", "import uav_secrecy.mobile"], {}),
]


def _run(src: Path, args: list[str], extra: dict[str, str]) -> float:
    env = dict(os.environ, PYTHONPATH=str(src), MPLBACKEND="Agg", **extra)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, *args], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
    return time.perf_counter() - t0


def _imports_cvxpy(src: Path) -> bool:
    env = dict(os.environ, PYTHONPATH=str(src))
    out = subprocess.run([sys.executable, "-c", "import sys, uav_secrecy.mobile; print('cvxpy' in sys.modules)"],
                         env=env, capture_output=True, text=True, check=True).stdout.strip()
    return out == "True"


def _compiled_current(src: Path) -> str:
    env = dict(os.environ, PYTHONPATH=str(src))
    code = ("try:\n    from uav_secrecy.aot import compiled_module\n    print(compiled_module() is not None)\n"
            "except ImportError:\n    print('n/a')")
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True).stdout.strip()


def _cold(runs: int) -> None:
    """``bound paper --time-limit 5`` on numba's JIT, each run with an empty numba cache."""
    print(f"\nuav-secrecy bound paper --time-limit 5 --json, UAV_SECRECY_AOT=0 and an empty NUMBA_CACHE_DIR ({runs} runs)")
    print(f"{'process s':>10s} {'compile_time_s':>15s} {'wall_time_s':>12s} {'gap %':>7s}")
    for _ in range(runs):
        with tempfile.TemporaryDirectory() as cache:
            env = dict(os.environ, PYTHONPATH=str(SRC), UAV_SECRECY_AOT="0", NUMBA_CACHE_DIR=cache)
            t0 = time.perf_counter()
            res = subprocess.run([sys.executable, "-m", "uav_secrecy.cli", "bound", "paper", "--time-limit", "5",
                                  "--json"], env=env, capture_output=True, text=True, check=True)
            wall = time.perf_counter() - t0
        out = json.loads(res.stdout)
        print(f"{wall:10.1f} {out['compile_time_s']:15.1f} {out['wall_time_s']:12.2f} {100 * out['gap']:7.2f}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--old-src", type=Path, default=None, help="src folder of the code to compare against")
    ap.add_argument("--cold", type=int, default=0, metavar="N", help="runs of a certificate with an empty numba cache")
    args = ap.parse_args()
    srcs = [("current", SRC)] + ([("old", args.old_src)] if args.old_src else [])
    print(f"median process wall time of {args.repeats} runs (after a warm-up), s")
    head = f"{'command':45s} {'current':>8s}" + (f" {'old':>8s} {'old/current':>11s}" if args.old_src else "")
    print(head)
    for label, cmd, extra in COMMANDS:
        times: dict[str, list[float]] = {name: [] for name, _ in srcs}
        for name, src in srcs:
            _run(src, cmd, extra)   # warm-up: disk cache, numba cache
        for _ in range(args.repeats):
            for name, src in srcs:   # alternating, so that drift of the machine's speed cancels in the ratio
                times[name].append(_run(src, cmd, extra))
        row = f"{label:45s} {statistics.median(times['current']):8.2f}"
        if args.old_src:
            ratio = statistics.median(o / c for o, c in zip(times["old"], times["current"]))
            row += f" {statistics.median(times['old']):8.2f} {ratio:11.2f}"
        print(row)
    for name, src in srcs:
        print(f"{name}: import uav_secrecy.mobile imports CVXPY: {_imports_cvxpy(src)}; "
              f"compiled kernels current: {_compiled_current(src)}")
    if args.cold:
        _cold(args.cold)


if __name__ == "__main__":
    main()
