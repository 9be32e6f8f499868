"""Cold-start process times of the CLI (issue #13 targets: `mobile paper --no-bound --json` <= 0.7 s,
`--help` <= 0.3 s, `import uav_secrecy.mobile` without CVXPY).

Each command runs as a fresh process ``--repeats`` times after one warm-up (warm disk and numba caches);
the median wall time is printed. With ``--old-src DIR`` (the ``src`` folder of another checkout, e.g.
``git worktree add /tmp/old <commit>``) every command also runs against that code, alternating with the
current one, and the table shows both medians and the median of the paired ratios.

    .venv/bin/python benchmarks/bench_startup.py [--repeats 5] [--old-src /tmp/old/src]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
COMMANDS = [
    ("uav-secrecy --help", ["-m", "uav_secrecy.cli", "--help"]),
    ("uav-secrecy mobile paper --no-bound --json", ["-m", "uav_secrecy.cli", "mobile", "paper", "--no-bound", "--json"]),
    ("uav-secrecy static paper --json", ["-m", "uav_secrecy.cli", "static", "paper", "--json"]),
    ("python -c 'import uav_secrecy.mobile'", ["-c", "import uav_secrecy.mobile"]),
]


def _run(src: Path, args: list[str]) -> float:
    env = dict(os.environ, PYTHONPATH=str(src), MPLBACKEND="Agg")
    t0 = time.perf_counter()
    subprocess.run([sys.executable, *args], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
    return time.perf_counter() - t0


def _imports_cvxpy(src: Path) -> bool:
    env = dict(os.environ, PYTHONPATH=str(src))
    out = subprocess.run([sys.executable, "-c", "import sys, uav_secrecy.mobile; print('cvxpy' in sys.modules)"],
                         env=env, capture_output=True, text=True, check=True).stdout.strip()
    return out == "True"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--old-src", type=Path, default=None, help="src folder of the code to compare against")
    args = ap.parse_args()
    srcs = [("current", SRC)] + ([("old", args.old_src)] if args.old_src else [])
    print(f"median process wall time of {args.repeats} runs (after a warm-up), s")
    head = f"{'command':45s} {'current':>8s}" + (f" {'old':>8s} {'old/current':>11s}" if args.old_src else "")
    print(head)
    for label, cmd in COMMANDS:
        times: dict[str, list[float]] = {name: [] for name, _ in srcs}
        for name, src in srcs:
            _run(src, cmd)   # warm-up: disk cache, numba cache
        for _ in range(args.repeats):
            for name, src in srcs:   # alternating, so that drift of the machine's speed cancels in the ratio
                times[name].append(_run(src, cmd))
        row = f"{label:45s} {statistics.median(times['current']):8.2f}"
        if args.old_src:
            ratio = statistics.median(o / c for o, c in zip(times["old"], times["current"]))
            row += f" {statistics.median(times['old']):8.2f} {ratio:11.2f}"
        print(row)
    for name, src in srcs:
        print(f"{name}: import uav_secrecy.mobile imports CVXPY: {_imports_cvxpy(src)}")


if __name__ == "__main__":
    main()
