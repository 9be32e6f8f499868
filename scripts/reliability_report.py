#!/usr/bin/env python
"""Run the reliability campaigns and write ``docs/reliability.md``.

    .venv/bin/python scripts/reliability_report.py                 # CI-sized campaigns (~2-4 min)
    .venv/bin/python scripts/reliability_report.py --scale 10      # nightly-sized (thousands of inputs)

Campaigns (the generators and classifiers are those of tests/test_fuzz.py, tests/test_faults.py and
tests/test_edge_cases.py, so the report and the tests check the same properties):

* fuzz: scenario dicts, scenario TOML files, study specs, the CLI in-process and the console script;
  every generated input is counted, whatever it triggers;
* faults: injected SCA back-end faults and convex-solver faults at random steps;
* interruptions: SIGINT during ``reproduce --quick`` and ``sweep`` (then a rerun);
* edge cases and determinism: the pytest file tests/test_edge_cases.py (pass/fail per test).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import pytest  # noqa: E402
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import test_faults as tf  # noqa: E402
import test_fuzz as fz  # noqa: E402

COLUMNS = ["valid", "error", "traceback", "internal-error", "multiline-error", "hang", "partial-file",
           "invalid-result"]


class _Capsys:
    """Minimal stand-in for pytest's capsys around ``cli.main`` (click writes to sys.stdout/stderr)."""

    def __init__(self):
        self._out, self._err = io.StringIO(), io.StringIO()
        self._stack = contextlib.ExitStack()

    def __enter__(self):
        self._stack.enter_context(contextlib.redirect_stdout(self._out))
        self._stack.enter_context(contextlib.redirect_stderr(self._err))
        return self

    def __exit__(self, *exc):
        self._stack.close()

    def readouterr(self):
        out, err = self._out.getvalue(), self._err.getvalue()
        self._out.seek(0), self._out.truncate()
        self._err.seek(0), self._err.truncate()
        return out, err


def _run(strategy, n: int, fn) -> None:
    def body(arg) -> None:
        fn(arg)

    s = settings(max_examples=n, deadline=None, database=None, derandomize=False,
                 suppress_health_check=list(HealthCheck))
    s(given(strategy)(body))()


def fuzz_campaigns(scale: float, tmp: Path) -> None:
    n = lambda pair: max(1, int(pair[0] * scale))  # noqa: E731
    _run(fz.scenario_dicts(allow_huge=True), n(fz.N_SCEN_DICT), lambda d: fz.classify_scenario_dict(d))

    counter = iter(range(10**9))

    def toml_body(args):
        payload, name = args
        path = fz._write(tmp / f"scen{next(counter)}", name, payload)
        fz.classify_scenario_file(path)
    huge_files = fz.toml_texts(allow_huge=True).map(lambda t: t.encode())
    _run(st.tuples(fz.raw_files | huge_files, st.sampled_from(fz.UNICODE_NAMES)), n(fz.N_SCEN_TOML), toml_body)
    _run(fz.spec_dicts(allow_huge=True), n(fz.N_SPEC), lambda d: fz.classify_spec(d))

    def cli_body(args):
        data, scen_payload, spec_data = args
        base = tmp / f"cli{next(counter)}"
        base.mkdir(parents=True)
        scen_path = fz._write(base, "scénario ✈", scen_payload)
        spec_text = fz._spec_to_toml(spec_data) or fz.QUICK_SPEC_PATH.read_text(encoding="utf-8")
        spec_path = base / "spëc.toml"
        spec_path.write_text(spec_text, encoding="utf-8")
        fz._prepare_cli_dir(base)
        argv, out_file = data.draw(fz.cli_argvs(scen_path, spec_path, base))
        with _Capsys() as cap:
            fz.classify_cli(argv, cap, out_file)
    scen = fz.toml_texts(allow_huge=True).map(lambda t: t.encode()) | st.just(fz.PAPER_TOML.encode())
    _run(st.tuples(st.data(), scen, fz.spec_dicts()), n(fz.N_CLI), cli_body)

    for case_id, argv, out_file, _, _ in fz.subprocess_cases(tmp / "sub"):
        fz._subprocess_outcome(argv, out_file)


def fault_campaigns(scale: float) -> list[dict]:
    rows = []
    seeds = range(max(2, int(2 * scale)))
    for kind in sorted(tf.FAULTS) + ["raise"]:
        for seed in seeds:
            rows.append({"layer": "SCA back end (register_method)", **tf.backend_fault_case(kind, seed)})
    mp = pytest.MonkeyPatch()
    for kind in tf.SOLVER_FAULTS:
        for seed in seeds:
            rows.append({"layer": "cvxpy Problem.solve (reference back end)", **tf.solver_fault_case(mp, kind, seed)})
    return rows


def interrupt_campaigns(tmp: Path) -> list[dict]:
    rows = []
    for jobs in (1, 2):
        rows.append(tf.interrupt_reproduce(tmp / f"repro{jobs}", jobs=jobs, min_done=4))
    for jobs in (1, 2):
        rows.append(tf.interrupt_sweep(tmp / f"sweep{jobs}", jobs=jobs, min_done=3))
    return rows


def edge_campaign(nightly: bool) -> list[tuple[str, str]]:
    env = dict(__import__("os").environ)
    if nightly:
        env["UAV_SECRECY_NIGHTLY"] = "1"
    res = subprocess.run([sys.executable, "-m", "pytest", str(ROOT / "tests" / "test_edge_cases.py"), "-q", "-rA",
                          "-p", "no:cacheprovider"], capture_output=True, text=True, cwd=ROOT, env=env)
    out = []
    for line in res.stdout.splitlines():
        for word in ("PASSED", "FAILED", "SKIPPED", "XFAIL", "ERROR"):
            if line.startswith(word + " "):
                out.append((line.split(" ", 1)[1].split(" - ")[0].replace("tests/test_edge_cases.py::", ""), word))
    return out


def _md_table(header: list[str], rows: list[list]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c).replace("|", "\\|").replace("\n", " ") for c in r) + " |" for r in rows]
    return lines


def write_report(path: Path, args, fuzz_s, faults, fault_s, interrupts, int_s, edges, edge_s) -> None:
    lines = ["# Reliability report", "",
             f"Generated by `{' '.join(['.venv/bin/python', 'scripts/reliability_report.py'] + sys.argv[1:])}` "
             f"on {time.strftime('%Y-%m-%d %H:%M')} (scale {args.scale:g}). Do not edit by hand; rerun the script.",
             "", "The same properties are enforced by `tests/test_fuzz.py`, `tests/test_faults.py` and "
             "`tests/test_edge_cases.py` (CI sizes; `UAV_SECRECY_NIGHTLY=1` for the nightly sizes).", "",
             "## 1. Inputs tried (fuzzing)", "",
             "Outcome classes: *valid* = a valid result; *error* = one line `error: ...` / one-line `ScenarioError`, "
             "exit 2; everything else is a defect: *traceback* (an exception escaped the loader or `main()`), "
             "*internal-error* (the CLI caught an unexpected exception: one line but exit 1), *multiline-error*, "
             "*hang* (> %g s), *partial-file* (a half-written or stray output file), *invalid-result*." % fz.HANG_S,
             ""]
    rows = []
    total = Counter()
    for campaign, c in fz.OUTCOMES.items():
        if campaign == "regressions":
            continue
        total.update(c)
        rows.append([campaign, sum(c.values())] + [c.get(k, 0) for k in COLUMNS] +
                    [sum(v for k, v in c.items() if k not in COLUMNS)])
    rows.append(["**total**", sum(total.values())] + [total.get(k, 0) for k in COLUMNS] +
                [sum(v for k, v in total.items() if k not in COLUMNS)])
    lines += _md_table(["campaign", "inputs"] + COLUMNS + ["other"], rows)
    lines += ["", f"Fuzzing wall time {fuzz_s:.0f} s.", ""]
    bad = {k: v for k, v in fz.BAD_EXAMPLES.items() if v and k != "regressions"}
    if bad:
        lines += ["Examples of defective outcomes (first few per campaign):", ""]
        for k, v in bad.items():
            for ex in v:
                lines.append(f"- `{k}`: {ex.replace('`', chr(39))[:300]}")
        lines.append("")

    lines += ["## 2. Faults injected", "",
              "Each fault is injected at a random SCA step (seeded) of `solve_mobile(paper, 'proposed', "
              f"duration_s={tf.DURATION:g}, method=<faulty>)`. Required: the plan is the last verified-feasible "
              "iterate (all constraints hold, `history` non-decreasing), with a status code and a one-line message "
              "naming the step.", ""]
    agg: dict[tuple, Counter] = {}
    for r in faults:
        agg.setdefault((r["layer"], r["kind"]), Counter())[r["outcome"]] += 1
    frows = []
    for (layer, kind), c in agg.items():
        example = next(r for r in faults if r["layer"] == layer and r["kind"] == kind)
        frows.append([layer, kind, sum(c.values()), ", ".join(f"{k}: {v}" for k, v in sorted(c.items())),
                      example.get("message", example.get("detail", ""))[:120]])
    lines += _md_table(["layer", "fault", "injections", "outcomes", "example message"], frows)
    n_bad = sum(1 for r in faults if r["outcome"] in ("raised", "wrong"))
    lines += ["", f"{len(faults)} faults injected, {n_bad} not handled (raised / wrong plan); "
              f"wall time {fault_s:.0f} s.", ""]

    lines += ["## 3. Interruptions tested (SIGINT to the process group, like Ctrl-C)", ""]
    irows = []
    for r in interrupts:
        damaged = r.get("damaged", r.get("bad_rows", []))
        rerun = (f"rc {r['rerun_rc']}, {r.get('rerun_cached', r.get('rerun_skipped'))} of "
                 f"{r.get('rerun_cases', r.get('rerun_total'))} reused") if r["rerun_rc"] == 0 else \
            f"rc {r['rerun_rc']}: {r.get('rerun_stderr', '')[:100]}"
        last = [ln for ln in r["stderr"].splitlines() if ln.strip()][-1:] or [""]
        irows.append([r["command"], r["seen_before_sigint"], r["rc"], r["exit_s"], last[0][:60],
                      "yes" if "Traceback" in r["stderr"] else "no", r["kept"], len(damaged),
                      len(r.get("tmp_leftovers", [])), rerun])
    lines += _md_table(["command", "finished before SIGINT", "exit code", "exit after (s)", "last stderr line",
                        "traceback", "finished cases kept", "damaged entries", "stray .tmp files", "rerun"], irows)
    lines += ["", f"Wall time {int_s:.0f} s.", ""]

    lines += ["## 4. Numerical edge cases and determinism", "",
              "`tests/test_edge_cases.py`: static and mobile (`method=reference`) solves checked with "
              "`TrajectoryProblem.violations` / `is_feasible`; determinism to 1e-9.", ""]
    lines += _md_table(["test", "result"], [[t, r] for t, r in edges])
    lines += ["", f"Wall time {edge_s:.0f} s.", ""]

    lines += ["## Summary", "",
              f"- inputs tried: {sum(total.values())}; valid {total.get('valid', 0)}, one-line errors "
              f"{total.get('error', 0)}, tracebacks {total.get('traceback', 0)}, internal errors (exit 1) "
              f"{total.get('internal-error', 0)}, hangs {total.get('hang', 0)}, partial files "
              f"{total.get('partial-file', 0)}",
              f"- faults injected: {len(faults)}; not handled: {n_bad}",
              f"- interruptions tested: {len(interrupts)}; clean exits: "
              f"{sum(r['rc'] in (0, 130) and 'Traceback' not in r['stderr'] for r in interrupts)}; finished work lost: "
              f"{sum(r['kept'] < r['seen_before_sigint'] for r in interrupts)}",
              f"- edge-case/determinism tests: {sum(r == 'PASSED' for _, r in edges)} passed, "
              f"{sum(r == 'FAILED' for _, r in edges)} failed, {sum(r == 'SKIPPED' for _, r in edges)} skipped", ""]
    path.write_text("\n".join(lines), encoding="utf-8")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scale", type=float, default=1.0, help="multiply the CI example counts (10 ~ nightly)")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "reliability.md")
    ap.add_argument("--skip-interrupts", action="store_true")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="uav-reliability-") as tmpdir:
        tmp = Path(tmpdir)
        t0 = time.perf_counter()
        fuzz_campaigns(args.scale, tmp / "fuzz")
        fuzz_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        faults = fault_campaigns(args.scale)
        fault_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        interrupts = [] if args.skip_interrupts else interrupt_campaigns(tmp / "int")
        int_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        edges = edge_campaign(nightly=args.scale >= 5)
        edge_s = time.perf_counter() - t0
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_report(args.out, args, fuzz_s, faults, fault_s, interrupts, int_s, edges, edge_s)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
