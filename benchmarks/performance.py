"""Regenerate ``docs/performance.md``: run every benchmark and write their outputs, dated once at the top.

    .venv/bin/python benchmarks/performance.py [--quick] [--out docs/performance.md] [--only TITLE ...]

``--only`` re-measures the sections of those titles and keeps the others as the page has them (each section
then states its own date). Each section is one command (a benchmark script of this folder, or a CLI command timed as a whole process)
with its output as printed. ``--quick`` runs the short versions (fewer repeats and sizes, no full
reproduction); the page says which. Nothing else writes measurements: the README and the code quote none.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PY = Path(sys.executable)
CLI = PY.with_name("uav-secrecy")


def _sections(quick: bool, tmp: Path) -> list[tuple[str, str, list[str]]]:
    """``(title, what it measures, argv)`` of every section, in page order."""
    bench = lambda name, *args: [str(PY), f"benchmarks/{name}", *args]  # noqa: E731
    timed = lambda *args: [str(PY), "benchmarks/performance.py", "--time", str(CLI), *args]  # noqa: E731
    sections = [
        ("Start-up and first run", "Whole-process times of the CLI (medians after a warm-up), with the compiled "
         "kernels and on numba's JIT; then first runs of a certificate without the compiled module and with an "
         "empty numba cache, the compilation (before the clock) apart from the certificate's own time.",
         bench("bench_startup.py", "--repeats", "3" if quick else "5", "--cold", "1" if quick else "2")),
        ("Quasi-stationary placement", "`solve_static` on the preset and the Fig. 2 region map.",
         bench("bench_static.py", *(["--repeat", "3"] if quick else []))),
        ("Mobile solver", "Whole AO solves from fly-hover-fly: the fast back end against the reference (CVXPY + "
         "Clarabel) and, when installed, CasADi + IPOPT; where the time goes; the slot scaling.",
         bench("bench_mobile.py", "--out", str(tmp / "mobile"), *(["--quick"] if quick else []))),
        ("Channel models", "The preset at T = 50 s under free space and the probabilistic-LoS channel of each "
         "environment: the mobile solve's time (interleaved medians) and its ratio to free space, the rate against "
         "CasADi + IPOPT from the same fly-hover-fly start, and the certificate's gap within 10 s.",
         bench("bench_channels.py", "--repeats", "3" if quick else "7", "--bound-time", "10")),
        ("Robust design", "Robust against nominal solve time (paired medians).",
         bench("bench_robust.py", *(["--repeats", "3"] if quick else []))),
        ("Energy budget", "The fast back end with a binding propulsion-energy budget against the solve without it, "
         "the preset (N = 100) and N = 2000, both modes (medians of warm in-process solves).",
         bench("bench_energy.py", "--repeats", "3" if quick else "9")),
        ("Cooperative jamming", "The joint design with the jammer of `paper-jammer` (N = 100, both modes, c = 0 and "
         "1) against the single-UAV solve and, when installed, CasADi + IPOPT from the same start (medians).",
         bench("bench_jamming.py", "--repeats", "3" if quick else "7")),
        ("Certificate, default budget", "`uav-secrecy bound paper --duration T` at every duration of Figs. 9-10 "
         "(30 s limit, 1 % tolerance); also written to `docs/bound_table.md`.",
         bench("bench_bound.py", "--out", "docs/bound_table.md")),
        ("Certificate, interactive budget", "The same rows with a 2 s limit and a 1.5 % tolerance.",
         bench("bench_bound.py", "--time-limit", "2", "--tolerance", "0.015")),
        ("Reproduction, quick", "`uav-secrecy reproduce --quick` (both readings, no certified bounds), one run.",
         timed("reproduce", "--quick", "--no-cache", "--out", str(tmp / "quick"))),
        ("Study", "`uav-secrecy sweep examples/study_quick.toml`, one run into a new store.",
         timed("sweep", "examples/study_quick.toml", "--store", str(tmp / "quick.sqlite"))),
    ]
    if not quick:
        sections.append(("Reproduction", "`uav-secrecy reproduce` (`make demo`: both readings with their "
                         "certified bounds and the extension), one run.",
                         timed("reproduce", "--no-cache", "--out", str(tmp / "full"))))
    return sections


def _machine() -> str:
    cpu = next((line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                if line.startswith("model name")), platform.processor()) if Path("/proc/cpuinfo").exists() \
        else platform.processor()
    import numba

    return (f"{os.cpu_count()} cores ({cpu}), Python {platform.python_version()}, numba {numba.__version__}, "
            f"load average {os.getloadavg()[0]:.1f} at the start")


def _time(argv: list[str]) -> int:
    """``--time CMD ...``: run CMD with its output discarded and print its wall time."""
    t0 = time.perf_counter()
    rc = subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL).returncode
    print(f"{time.perf_counter() - t0:.1f} s wall (exit status {rc})")
    return rc


def _shown(text: str, tmp: str) -> str:
    """``text`` as a reader would type it: the interpreter, the CLI and the timing wrapper by name, temporary
    paths as ``<tmp>``."""
    for path, name in ((f"{PY} benchmarks/performance.py --time {CLI}", "uav-secrecy"), (str(CLI), "uav-secrecy"),
                       (str(PY), "python"), (tmp, "<tmp>")):
        text = text.replace(path, name)
    return text


def main() -> int:
    if sys.argv[1:2] == ["--time"]:
        return _time(sys.argv[2:])
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--quick", action="store_true", help="the short version of every benchmark")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "performance.md")
    ap.add_argument("--only", nargs="+", metavar="TITLE", help="re-measure these sections, keep the others")
    args = ap.parse_args()
    env = dict(os.environ, MPLBACKEND="Agg")
    with tempfile.TemporaryDirectory() as tmp:
        sections = _sections(args.quick, Path(tmp))
        if args.only:
            return _update(args, sections, tmp, env)
        page = ["# Performance", "",
                f"Measured on {datetime.date.today().isoformat()} by `.venv/bin/python benchmarks/performance.py"
                f"{' --quick' if args.quick else ''}` (rerun it to regenerate this page) on {_machine()}. The machine "
                "is shared, so its speed drifts from run to run: compare medians and ratios, not single times.", ""]
        for title, what, argv in sections:
            page += _run(title, what, argv, tmp, env)
    page.append(f"Load average at the end: {os.getloadavg()[0]:.1f}.\n")
    args.out.write_text("\n".join(page))
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


def _run(title: str, what: str, argv: list[str], tmp: str, env: dict) -> list[str]:
    print(f"== {title}", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    res = subprocess.run(argv, cwd=ROOT, env=env, capture_output=True, text=True)
    output = (res.stdout.rstrip() or "(no output)") + ("" if res.returncode == 0 else
                                                       f"\nexit status {res.returncode}: {res.stderr[-500:]}")
    return [f"## {title}", "", what, "", f"`{_shown(' '.join(argv), tmp)}` ({time.perf_counter() - t0:.0f} s):",
            "", "```", _shown(output, tmp), "```", ""]


def _update(args, sections, tmp: str, env: dict) -> int:
    """``--only``: the page with the named sections re-measured (dated, with the machine's load) in page order."""
    titles = [t for t, _, _ in sections]
    unknown = [t for t in args.only if t not in titles]
    if unknown:
        print(f"error: --only: unknown section {unknown[0]!r}; sections: {', '.join(titles)}", file=sys.stderr)
        return 2
    text = args.out.read_text() if args.out.exists() else "# Performance\n"
    head, *parts = text.split("\n## ")
    old = {part.split("\n", 1)[0]: "## " + part.rstrip("\n").split("\nLoad average at the end")[0].rstrip("\n")
           for part in parts}
    tail = next((line for line in text.splitlines() if line.startswith("Load average at the end")), "")
    page = [head.rstrip("\n"), ""]
    for title, what, argv in sections:
        if title in args.only:
            block = _run(title, what + f" Re-measured on {datetime.date.today().isoformat()} alone "
                                       f"(`--only`), on {_machine()}.", argv, tmp, env)
            page += block
        elif title in old:
            page += [old[title], ""]
    page.append(tail + "\n" if tail else "")
    args.out.write_text("\n".join(page))
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
