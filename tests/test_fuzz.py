"""Fuzzing the scenario loader, the study-spec loader and the CLI.

Property: every input gives either a valid result or ONE line ``error: ...`` with exit status 2 --
never a traceback, an ``internal error`` (exit 1), a hang or a partial output file.

* CI (default): a few hundred generated inputs in total, derandomized (same inputs every run), < 60 s.
* Nightly: ``UAV_SECRECY_NIGHTLY=1 pytest tests/test_fuzz.py`` runs thousands of random inputs
  (the ``nightly`` tests are skipped otherwise).

The classifiers (``classify_*``) return an outcome label instead of asserting, so
``scripts/reliability_report.py`` reuses them to count outcomes for ``docs/reliability.md``.

Bugs this campaign found (huge TOML integers, duration/slot overflow, tomllib's ValueError, a raising
SCA back end, huge integers in study specs) are fixed; regression tests for each are at the bottom.
"""

from __future__ import annotations

import contextlib
import copy
import json
import math
import os
import signal
import string
import sys
import tomllib
from collections import Counter
from pathlib import Path
from typing import Any, Callable

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from conftest import ROOT, run_cli

from uav_secrecy.cli import main as cli_main
from uav_secrecy.scenario import Scenario, ScenarioError, load_scenario
from uav_secrecy.studies.spec import StudySpec, load_spec, parse_spec

NIGHTLY = os.environ.get("UAV_SECRECY_NIGHTLY") == "1"
nightly = pytest.mark.skipif(not NIGHTLY, reason="nightly fuzz campaign: set UAV_SECRECY_NIGHTLY=1")

# examples per campaign: (CI, nightly)
N_SCEN_DICT = (150, 3000)
N_SCEN_TOML = (80, 1500)
N_SPEC = (50, 800)
N_CLI = (60, 600)

HANG_S = 20.0  # an in-process call that takes longer than this counts as a hang

PAPER_TOML = (ROOT / "src" / "uav_secrecy" / "presets" / "paper.toml").read_text(encoding="utf-8")
PAPER = tomllib.loads(PAPER_TOML)
QUICK_SPEC_PATH = ROOT / "examples" / "study_quick.toml"
QUICK_SPEC = tomllib.loads(QUICK_SPEC_PATH.read_text(encoding="utf-8"))
UNICODE_NAMES = ["сценарий", "シナリオ ✈", "naïve résumé", "spa ce", "emoji-🛩️", "tab\tname", "ünï-çødé",
                 "-dash", "a'quote\"", "semi;colon"]


# --------------------------------------------------------------------------- #
# Outcome bookkeeping and time limits
# --------------------------------------------------------------------------- #
class Hang(Exception):
    """Raised by :func:`time_limit` when a call runs longer than allowed."""


@contextlib.contextmanager
def time_limit(seconds: float):
    """SIGALRM-based wall-clock limit (main thread only; a no-op elsewhere)."""
    import threading

    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "setitimer"):
        yield
        return

    def handler(signum, frame):  # noqa: ARG001
        raise Hang(f"took longer than {seconds:g} s")

    old = signal.signal(signal.SIGALRM, handler)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


GOOD = {"valid", "error"}  # acceptable outcome labels
#: campaign -> Counter of outcome labels (filled by the tests; read by the report script)
OUTCOMES: dict[str, Counter] = {}
#: campaign -> a few example inputs of each bad outcome (for the report)
BAD_EXAMPLES: dict[str, list[str]] = {}


def record(campaign: str, outcome: str, detail: str = "") -> str:
    OUTCOMES.setdefault(campaign, Counter())[outcome] += 1
    if outcome not in GOOD and len(BAD_EXAMPLES.setdefault(campaign, [])) < 5:
        BAD_EXAMPLES[campaign].append(detail[:400])
    return outcome


# --------------------------------------------------------------------------- #
# Strategies
# --------------------------------------------------------------------------- #
SPECIAL_NUMBERS = [0, 0.0, -0.0, -1, 1, 2, 3, 4, 2.0, 4.0, 4.000001, 1.999999, -1e-300, 1e-300, 5e-324, 1e-9,
                   1e308, -1e308, 1e7, 1e7 + 1, -1e7 - 1, 1e12, float("nan"), float("inf"), float("-inf"),
                   2**63 - 1, -(2**63), 150.0, 250.0, 200.0, 0.5, 100, -100, 101]
numbers = st.one_of(st.sampled_from(SPECIAL_NUMBERS), st.floats(allow_nan=True, allow_infinity=True),
                    st.integers(min_value=-(2**64), max_value=2**64),
                    st.floats(min_value=-1e4, max_value=1e4))
huge_ints = st.sampled_from([10**400, -(10**400), 2**1100])
junk = st.one_of(st.none(), st.booleans(), st.text(max_size=12), st.sampled_from(["", "30", "nan", "inf", "1e3"]),
                 st.lists(st.integers(-5, 5), max_size=3), st.dictionaries(st.text(max_size=4), st.integers(), max_size=2),
                 st.lists(st.lists(st.floats(), max_size=3), max_size=2))
values = st.one_of(numbers, numbers, junk)
coords = st.one_of(st.floats(min_value=-2000, max_value=2000), numbers)
point2 = st.one_of(st.lists(coords, min_size=2, max_size=2), st.lists(coords, min_size=0, max_size=4), junk)
point3 = st.one_of(st.tuples(st.floats(-2000, 2000), st.floats(-2000, 2000), st.floats(100, 300)).map(list),
                   st.lists(coords, min_size=3, max_size=3), st.lists(coords, max_size=5), junk)


@st.composite
def node_lists(draw):
    kind = draw(st.sampled_from(["empty", "small", "small", "coincident", "near", "big", "junk"]))
    if kind == "empty":
        return []
    if kind == "small":
        return draw(st.lists(point2, min_size=1, max_size=8))
    if kind == "coincident":
        p = [draw(st.floats(-500, 500)), draw(st.floats(-500, 500))]
        return [list(p) for _ in range(draw(st.integers(2, 5)))]
    if kind == "near":  # almost coincident: 1e-7 m apart (duplicate) or 1e-5 m apart (distinct)
        eps = draw(st.sampled_from([1e-7, 1e-5, 0.0]))
        return [[0.0, 300.0], [eps, 300.0]]
    if kind == "big":  # enormous lists, around the 2000 (dense check) and 10000 (limit) thresholds
        n = draw(st.sampled_from([1999, 2001, 5000, 10_000, 10_001, 20_000]))
        dup = draw(st.booleans())
        pts = [[float(i % 1000) * 3.0, float(i // 1000) * 3.0] for i in range(n)]
        if dup:
            pts[-1] = list(pts[0])
        return pts
    return draw(junk)


SECTIONS = ["channel", "nodes", "uav", "mission"]


@st.composite
def scenario_dicts(draw, allow_huge: bool = True):
    """The paper preset with 0-4 random mutations (wrong types, odd numbers, missing/extra keys, ...)."""
    data = copy.deepcopy(PAPER)
    if draw(st.booleans()):
        data.pop("mission")
    for _ in range(draw(st.integers(0, 4))):
        op = draw(st.sampled_from(["set", "set", "set", "nodes", "point3", "del", "del_section", "add_key",
                                   "add_table", "section_junk", "meta", "huge"]))
        present = [s for s in SECTIONS if isinstance(data.get(s), dict)]
        if op in ("set", "del", "add_key", "point3") and not present:
            continue
        if op == "set":
            sec = draw(st.sampled_from(present))
            keys = list(PAPER[sec])
            data[sec][draw(st.sampled_from(keys))] = draw(values)
        elif op == "nodes" and isinstance(data.get("nodes"), dict):
            data["nodes"][draw(st.sampled_from(["receivers", "eavesdroppers"]))] = draw(node_lists())
        elif op == "point3" and isinstance(data.get("mission"), dict):
            data["mission"][draw(st.sampled_from(["start_m", "end_m"]))] = draw(point3)
        elif op == "del":
            sec = draw(st.sampled_from(present))
            if data[sec]:
                data[sec].pop(draw(st.sampled_from(sorted(data[sec]))))
        elif op == "del_section":
            data.pop(draw(st.sampled_from(SECTIONS)), None)
        elif op == "add_key":
            sec = draw(st.sampled_from(present))
            data[sec][draw(st.sampled_from(["alpha", "path_loss_exponen", "extra", "receiver", "", "ü"]))] = draw(values)
        elif op == "add_table":
            data[draw(st.sampled_from(["chanel", "extra", "Mission", "", "uavs"]))] = {"x": 1}
        elif op == "section_junk":
            data[draw(st.sampled_from(SECTIONS))] = draw(junk)
        elif op == "meta":
            data["meta"] = draw(st.one_of(st.dictionaries(st.text(max_size=5), st.text(max_size=5)), junk))
        elif op == "huge" and allow_huge and present:
            sec = draw(st.sampled_from(present))
            data[sec][draw(st.sampled_from(list(PAPER[sec])))] = draw(huge_ints)
    return data


TOML_CHARS = list("[]{}=\"',.#\\\n\t -+_:e0123456789") + ["ü", "\u2028", "\x00", "\x7f", "✈"]
NUMERIC_LITERALS = ["nan", "inf", "-inf", "+inf", "1e400", "-1e400", "0x10", "0o17", "0b11", "1_000", "9" * 30,
                    "1e-400", "5e-324", "-0.0", "true", '"30"', "[]", "{}", "1979-05-27", "07:32:00", "0", "-1",
                    "[[0.0, 0.0], [0.0, 0.0]]", "[1, 2, 3]", "'x'", "1.", ".5", "1e", "--1"]


@st.composite
def toml_texts(draw, allow_huge: bool = True):
    """Mutated paper TOML text: character edits and replaced literals (mostly invalid TOML)."""
    text = PAPER_TOML
    if draw(st.booleans()):
        text = text.split("[mission]")[0]
    lines = text.split("\n")
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["literal", "literal", "char", "delete", "dup_line", "drop_line", "truncate"]))
        if op == "literal":
            idx = [i for i, ln in enumerate(lines) if "=" in ln]
            if not idx:
                continue
            i = draw(st.sampled_from(idx))
            key = lines[i].split("=")[0]
            lit = draw(st.sampled_from(NUMERIC_LITERALS + (["9" * 5000, "1" + "0" * 400] if allow_huge else [])))
            lines[i] = f"{key}= {lit}"
        elif op == "char":
            i = draw(st.integers(0, len(lines) - 1))
            pos = draw(st.integers(0, len(lines[i])))
            lines[i] = lines[i][:pos] + draw(st.sampled_from(TOML_CHARS)) + lines[i][pos:]
        elif op == "delete":
            i = draw(st.integers(0, len(lines) - 1))
            if lines[i]:
                pos = draw(st.integers(0, len(lines[i]) - 1))
                lines[i] = lines[i][:pos] + lines[i][pos + 1:]
        elif op == "dup_line":
            i = draw(st.integers(0, len(lines) - 1))
            lines.insert(i, lines[i])
        elif op == "drop_line" and len(lines) > 1:
            lines.pop(draw(st.integers(0, len(lines) - 1)))
        elif op == "truncate":
            joined = "\n".join(lines)
            lines = joined[: draw(st.integers(0, len(joined)))].split("\n")
    return "\n".join(lines)


raw_files = st.one_of(
    toml_texts().map(lambda t: t.encode("utf-8")),
    st.binary(max_size=200),
    st.just(b""), st.just(b"\xff\xfe\x00[channel]"), st.just(PAPER_TOML.encode("utf-16")),
    st.text(max_size=200).map(lambda t: t.encode("utf-8", "surrogatepass") if t.isprintable() else b"x = 1"),
)


def _write(tmp: Path, name: str, payload: bytes) -> Path:
    tmp.mkdir(parents=True, exist_ok=True)
    path = tmp / f"{name}.toml"
    path.write_bytes(payload)
    return path


# --------------------------------------------------------------------------- #
# Classifiers
# --------------------------------------------------------------------------- #
def _check_valid_scenario(sc: Scenario) -> None:
    assert isinstance(sc, Scenario)
    again = Scenario.from_dict(sc.to_dict(), name=sc.name)  # a valid scenario round-trips
    assert again == sc
    assert tomllib.loads(sc.to_toml()) == sc.to_dict()
    assert 2.0 <= sc.channel.path_loss_exponent <= 4.0
    assert 0 < sc.uav.altitude_min_m <= sc.uav.altitude_max_m
    assert sc.nodes.num_receivers >= 1


def classify_call(campaign: str, fn: Callable[[], Any], check: Callable[[Any], None], label: str) -> str:
    """Run ``fn``; valid (passes ``check``) / error (one-line ScenarioError) / multiline / traceback / hang."""
    try:
        with time_limit(HANG_S):
            result = fn()
    except ScenarioError as exc:
        text = str(exc)
        if "\n" in text or "\r" in text or not text.strip():
            return record(campaign, "multiline-error", f"{label}: {text!r}")
        return record(campaign, "error")
    except Hang as exc:
        return record(campaign, "hang", f"{label}: {exc}")
    except Exception as exc:  # noqa: BLE001
        return record(campaign, "traceback", f"{type(exc).__name__}: {exc} <- input {label}"[:400])
    try:
        check(result)
    except Exception as exc:  # noqa: BLE001
        return record(campaign, "invalid-result", f"{label}: {type(exc).__name__}: {exc}")
    return record(campaign, "valid")


def classify_scenario_dict(data: Any, campaign: str = "scenario-dict") -> str:
    return classify_call(campaign, lambda: Scenario.from_dict(data), _check_valid_scenario, _short(data))


def classify_scenario_file(path: Path, campaign: str = "scenario-toml") -> str:
    return classify_call(campaign, lambda: load_scenario(path), _check_valid_scenario,
                         f"{path.name}: {path.read_bytes()[:200]!r}")


def _check_spec(spec: StudySpec) -> None:
    assert isinstance(spec, StudySpec)
    assert 1 <= spec.num_cases <= 1_000_000
    json.dumps(spec.to_dict(), allow_nan=False, default=str)


def classify_spec(data: Any, base_dir: Path = ROOT / "examples", campaign: str = "spec-dict") -> str:
    return classify_call(campaign, lambda: parse_spec(data, base_dir=base_dir, default_name="fuzz"), _check_spec,
                         _short(data))


def classify_spec_file(path: Path, campaign: str = "spec-toml") -> str:
    return classify_call(campaign, lambda: load_spec(path), _check_spec, f"{path.name}: {path.read_bytes()[:200]!r}")


def _short(data: Any) -> str:
    try:
        return json.dumps(data, default=repr)[:300]
    except (ValueError, TypeError):
        return repr(data)[:300]


def _tmp_leftovers(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.rglob("*") if p.name.endswith(".tmp") or p.name.startswith(".tmp-"))


def classify_cli(argv: list[str], capsys, out_file: Path | None = None, campaign: str = "cli-inprocess") -> str:
    """``main(argv)`` in-process: rc 0 (valid; JSON parses when --json), or rc 2 with one ``error:`` line on
    stderr and nothing on stdout; never rc 1 (internal error) or an escaping exception; ``--out`` files are
    either absent or complete JSON; no temporary files left behind."""
    label = " ".join(repr(a) if (" " in a or not a) else a for a in argv)
    capsys.readouterr()
    try:
        with time_limit(HANG_S):
            rc = cli_main(list(argv))
    except Hang as exc:
        capsys.readouterr()
        return record(campaign, "hang", f"{label}: {exc}")
    except BaseException as exc:  # noqa: BLE001 - SystemExit included: main(argv) must return
        capsys.readouterr()
        return record(campaign, "traceback", f"{label}: {type(exc).__name__}: {exc}")
    out, err = capsys.readouterr()
    err_lines = [ln for ln in err.splitlines() if ln.strip()]
    if "Traceback" in err or "Traceback" in out:
        return record(campaign, "traceback", f"{label}: {err[-300:]}")
    if out_file is not None:
        leftovers = _tmp_leftovers(out_file.parent) if out_file.parent.is_dir() else []
        if leftovers:
            return record(campaign, "partial-file", f"{label}: leftovers {leftovers}")
        if out_file.exists():
            try:
                json.loads(out_file.read_text(encoding="utf-8"))
            except (ValueError, UnicodeDecodeError):
                return record(campaign, "partial-file", f"{label}: {out_file} is not complete JSON")
            if rc != 0:
                return record(campaign, "partial-file", f"{label}: rc={rc} but {out_file} was written")
    if rc == 0:
        if "--json" in argv and "--help" not in argv and "-h" not in argv:
            try:
                json.loads(out)
            except ValueError:
                return record(campaign, "invalid-result", f"{label}: --json output is not JSON: {out[:200]!r}")
        return record(campaign, "valid")
    if rc == 2:
        if not err_lines and out.lstrip().startswith("Usage:"):  # bare group: help on stdout, exit 2
            return record(campaign, "error")
        if len(err_lines) == 1 and err_lines[0].startswith("error: ") and out == "":
            return record(campaign, "error")
        return record(campaign, "multiline-error", f"{label}: stdout={out[:150]!r} stderr={err[:300]!r}")
    if rc == 1:
        return record(campaign, "internal-error", f"{label}: {err.strip()[:300]}")
    return record(campaign, f"exit-{rc}", f"{label}: {err.strip()[:300]}")


# --------------------------------------------------------------------------- #
# CLI argv strategies
# --------------------------------------------------------------------------- #
num_strings = st.one_of(st.sampled_from(["nan", "inf", "-inf", "1e308", "-1e308", "1e400", "0", "-0", "-5", "abc", "",
                                         "1e-300", "41", "41.3", "40", "40.5", "50", "100", "-100", "30", "1_0",
                                         "0x10", "٣", "1,5", " 41", "200", "150", "250", "10", "40000"]),
                        st.floats(allow_nan=True, allow_infinity=True).map(repr),
                        st.integers(-10**6, 10**6).map(str))
token = st.one_of(st.text(alphabet=string.printable + "üé✈—", max_size=10),
                  st.sampled_from(["--json", "--help", "-h", "--frobnicate", "--", "-", "paper", "--quick", "--version"]))


@st.composite
def cli_argvs(draw, scenario_path: Path, spec_path: Path, out_dir: Path):
    """(argv, out_file or None). Only commands that validate or solve quickly (no SCA, no reproduce)."""
    kind = draw(st.sampled_from(["show", "show", "static", "mobile", "mobile", "sweep", "store", "random"]))
    scen = draw(st.sampled_from(["paper", str(scenario_path), str(scenario_path), "nosuch", "nosuch.toml", "",
                                 str(out_dir), "/dev/null"]))
    out_file = None
    if kind == "show":
        argv = ["show", scen]
    elif kind == "static":
        argv = ["static", scen]
        if draw(st.booleans()):
            argv += ["--power-dbm", draw(num_strings)]
        else:  # valid solves are slow-ish (0.5 s); keep most static runs at invalid input
            argv += ["--power-dbm", draw(st.sampled_from(["nan", "inf", "1e308", "abc", "-1000", "101"]))]
        if draw(st.booleans()):
            argv += ["--eavesdroppers", draw(st.sampled_from(["colluding", "non-colluding", "both", ""]))]
    elif kind == "mobile":
        # --no-bound: the certified upper bound costs up to 30 s per solve (covered by its own tests)
        argv = ["mobile", scen, "--no-bound", "--scheme", draw(st.sampled_from(["fhf-constant", "fhf-adaptive", "4d", ""]))]
        if draw(st.booleans()):
            argv += ["--duration", draw(num_strings)]
        if draw(st.booleans()):
            argv += ["--eavesdroppers", draw(st.sampled_from(["colluding", "non-colluding", "x"]))]
        if draw(st.booleans()):
            argv += ["--method", draw(st.sampled_from(["reference", "magic", "", "fast"]))]
        if draw(st.booleans()):
            argv += ["--altitude-m", draw(num_strings)]
        if draw(st.booleans()):
            name = draw(st.sampled_from(UNICODE_NAMES + ["plan"]))
            where = draw(st.sampled_from(["ok", "ok", "missing-dir", "is-dir"]))
            if where == "ok":
                out_file = out_dir / f"{name}.json"
            elif where == "missing-dir":
                out_file = out_dir / "no such dir" / f"{name}.json"
            else:
                out_file = out_dir
            argv += ["--out", str(out_file)]
            if where != "ok":
                out_file = None
    elif kind == "sweep":
        argv = ["sweep", draw(st.sampled_from([str(spec_path), str(spec_path), str(QUICK_SPEC_PATH), "nosuch.toml",
                                               str(out_dir)])), "--dry-run"]
        if draw(st.booleans()):
            argv.append("--json")
        if draw(st.booleans()):
            argv += ["--jobs", draw(st.sampled_from(["0", "1", "-1", "x", "2000"]))]
        if draw(st.booleans()):
            argv += ["--store", str(out_dir / draw(st.sampled_from(["s.sqlite", "garbage.sqlite", "ü.sqlite"])))]
    elif kind == "store":
        cmd = draw(st.sampled_from(["export", "plot-study"]))
        store = out_dir / draw(st.sampled_from(["garbage.sqlite", "missing.sqlite", "empty.sqlite"]))
        argv = [cmd, str(store), "--out", str(out_dir / draw(st.sampled_from(["x.csv", "x.parquet", "x.txt", "figs"])))]
    else:
        argv = draw(st.lists(token, max_size=4))
    if draw(st.integers(0, 9)) == 0:
        argv.insert(draw(st.integers(0, len(argv))), draw(token))
    return argv, out_file


def _prepare_cli_dir(out_dir: Path) -> None:
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "garbage.sqlite").write_bytes(b"this is not a database\x00" * 50)
    (out_dir / "empty.sqlite").write_bytes(b"")


# --------------------------------------------------------------------------- #
# CI campaigns (derandomized)
# --------------------------------------------------------------------------- #
def _settings(n: int):
    return settings(max_examples=n, deadline=None, derandomize=not NIGHTLY, database=None, print_blob=True,
                    suppress_health_check=list(HealthCheck))


def _assert_good(outcome: str, campaign: str) -> None:
    assert outcome in GOOD, (outcome, BAD_EXAMPLES.get(campaign, [])[-1:])


def _scenario_dict_body(data):
    _assert_good(classify_scenario_dict(data), "scenario-dict")


def _scenario_toml_body(tmp: Path, payload: bytes, name: str):
    path = _write(tmp, name, payload)
    _assert_good(classify_scenario_file(path), "scenario-toml")


@_settings(N_SCEN_DICT[0])
@given(scenario_dicts())
def test_fuzz_scenario_dict(data):
    _scenario_dict_body(data)


@_settings(N_SCEN_TOML[0])
@given(payload=raw_files, name=st.sampled_from(UNICODE_NAMES))
def test_fuzz_scenario_toml(tmp_path_factory, payload, name):
    _scenario_toml_body(tmp_path_factory.mktemp("scen"), payload, name)


# -- study specs --------------------------------------------------------------- #
@st.composite
def spec_dicts(draw, allow_huge: bool = True):
    """The quick example spec with 0-3 mutations. Topology counts stay small (<= 50) so that a valid
    spec expands quickly; very large specs are covered by the MAX_CASES test below."""
    data = copy.deepcopy(QUICK_SPEC)
    for _ in range(draw(st.integers(0, 3))):
        table = draw(st.sampled_from(["study", "solver", "grid", "topologies", "new", "drop"]))
        if table == "drop":
            data.pop(draw(st.sampled_from(["study", "solver", "grid", "topologies"])), None)
            continue
        if table == "new":
            data[draw(st.sampled_from(["meta", "grids", "Study", ""]))] = draw(st.one_of(st.just({"a": 1}), junk))
            continue
        sec = data.setdefault(table, {})
        if not isinstance(sec, dict):
            continue
        if table == "study":
            key = draw(st.sampled_from(["name", "base", "schemes", "modes", "methods", "solver",
                                        "check_feasibility", "bogus"]))
            sec[key] = draw(st.one_of(values, st.sampled_from(
                ["paper", "", "nosuch", "../examples/nothing.toml", "proposed", ["proposed", "proposed"],
                 ["colluding"], ["fast"], ["re ference"], "os:system", "uav_secrecy.mobile:nothing", ":",
                 ["2d", "fhf-constant"], [], str(ROOT / "examples"), "сценарий.toml"])))
        elif table == "solver":
            key = draw(st.sampled_from(["fixed_altitude_m", "max_iterations", "tol", "solver", "bogus"]))
            sec[key] = draw(values)
        elif table == "grid":
            key = draw(st.sampled_from(["mission.duration_s", "mission.slot_s", "uav.max_power_dbm",
                                        "channel.path_loss_exponent", "nodes.receivers", "nodes.eavesdropper_mode",
                                        "mission.durations", "bogus", "a.b.c", "uav.altitude_min_m"]))
            sec[key] = draw(st.one_of(st.lists(values, max_size=4), values,
                                      st.lists(st.floats(30, 200), min_size=1, max_size=3, unique=True)))
        else:
            key = draw(st.sampled_from(["count", "seed", "region_m", "receivers", "eavesdroppers", "min_separation_m",
                                        "min_receiver_separation_m", "min_eavesdropper_separation_m",
                                        "min_receiver_eavesdropper_m", "max_attempts", "bogus"]))
            if key == "count":
                sec[key] = draw(st.one_of(st.integers(-2, 50), junk))
            elif key == "max_attempts":
                sec[key] = draw(st.one_of(st.integers(-1, 300), junk))
            elif key in ("receivers", "eavesdroppers"):
                sec[key] = draw(st.one_of(st.integers(-1, 12), st.lists(st.integers(-1, 8), max_size=3), junk))
            elif key == "region_m":
                sec[key] = draw(st.one_of(st.lists(st.lists(numbers, min_size=2, max_size=2), min_size=2, max_size=2),
                                          junk, st.just([[0.0, 0.0], [0.0, 1.0]])))
            else:
                sec[key] = draw(st.one_of(values, st.floats(0, 2000)))
        if allow_huge and draw(st.integers(0, 5)) == 0:
            sec[draw(st.sampled_from(list(sec) or ["x"]))] = draw(huge_ints)
    return data


def _spec_body(data):
    _assert_good(classify_spec(data), "spec-dict")


@_settings(N_SPEC[0])
@given(spec_dicts())
def test_fuzz_spec_dict(data):
    _spec_body(data)


def test_spec_files_and_limits(tmp_path):
    """A few spec files: unicode names, bad bytes, and a spec that expands beyond MAX_CASES."""
    good = QUICK_SPEC_PATH.read_text(encoding="utf-8")
    texts = {
        "ünïcødé spec": good, "empty": "", "binary": "\xff\xfe", "truncated": good[:200],
        "max-cases": good.replace("count = 4", "count = 1000000"),
        "dup-key": good + '\n[study]\nname = "again"\n',
    }
    for name, text in texts.items():
        path = tmp_path / f"{name}.toml"
        if name == "binary":
            path.write_bytes(b"\xff\xfe\x00\x01")
        else:
            path.write_text(text, encoding="utf-8")
        outcome = classify_spec_file(path)
        _assert_good(outcome, "spec-toml")
        if name != "ünïcødé spec":
            assert outcome == "error", name
    assert OUTCOMES["spec-toml"]["valid"] >= 1


# -- CLI ------------------------------------------------------------------------- #
def _cli_body(base: Path, capsys, data, scen_payload: bytes, spec_data):
    base.mkdir(parents=True, exist_ok=True)
    scen_path = _write(base, "scénario ✈", scen_payload)
    spec_text = _spec_to_toml(spec_data)
    assume(spec_text is not None)
    spec_path = base / "spëc.toml"
    spec_path.write_text(spec_text, encoding="utf-8")
    _prepare_cli_dir(base)
    argv, out_file = data.draw(cli_argvs(scen_path, spec_path, base))
    if out_file is not None and out_file.exists():
        out_file.unlink()
    _assert_good(classify_cli(argv, capsys, out_file), "cli-inprocess")


def _spec_to_toml(data: dict) -> str | None:
    """Serialise a (mutated) spec dict to TOML; None when it contains values TOML cannot express."""
    def val(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, int):
            return str(v)
        if isinstance(v, float):
            return repr(v) if math.isfinite(v) else ("nan" if v != v else ("inf" if v > 0 else "-inf"))
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{" + ", ".join(f"{json.dumps(k)} = {val(x)}" for k, x in v.items()) + "}"
        raise TypeError
    try:
        lines = []
        for table, body in data.items():
            if not isinstance(body, dict):
                return None
            lines.append(f"[{json.dumps(table)}]")
            lines += [f"{json.dumps(k)} = {val(v)}" for k, v in body.items()]
        text = "\n".join(lines) + "\n"
        tomllib.loads(text)
        return text
    except (TypeError, ValueError, tomllib.TOMLDecodeError):
        return None


@_settings(N_CLI[0])
@given(data=st.data(), scen_payload=toml_texts().map(lambda t: t.encode()) | st.just(PAPER_TOML.encode()),
       spec_data=spec_dicts())
def test_fuzz_cli_inprocess(tmp_path_factory, capsys, data, scen_payload, spec_data):
    _cli_body(tmp_path_factory.mktemp("cli"), capsys, data, scen_payload, spec_data)


# -- the real console script (a handful) --------------------------------------- #
def _subprocess_outcome(args: list[str], out_file: Path | None = None) -> str:
    res = run_cli(*args, timeout=120)
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    if "Traceback" in res.stderr:
        return record("cli-subprocess", "traceback", f"{args}: {res.stderr[-300:]}")
    if out_file is not None and out_file.exists() and res.returncode != 0:
        return record("cli-subprocess", "partial-file", f"{args}: wrote {out_file} but exit {res.returncode}")
    if res.returncode == 0:
        return record("cli-subprocess", "valid")
    if res.returncode == 2 and len(lines) == 1 and lines[0].startswith("error: ") and res.stdout == "":
        return record("cli-subprocess", "error")
    if res.returncode == 1:
        return record("cli-subprocess", "internal-error", f"{args}: {res.stderr.strip()[:300]}")
    return record("cli-subprocess", f"exit-{res.returncode}", f"{args}: {res.stderr.strip()[:300]}")


def subprocess_cases(tmp: Path) -> list[tuple[str, list[str], Path | None, str, str | None]]:
    """(id, argv, out_file, expected outcome, known bug or None) for the real console script."""
    tmp.mkdir(parents=True, exist_ok=True)
    uni = tmp / "ünï ✈ dir"
    uni.mkdir(exist_ok=True)
    (uni / "сценарий.toml").write_text(PAPER_TOML, encoding="utf-8")
    (tmp / "alpha.toml").write_text(PAPER_TOML.replace("path_loss_exponent = 2.0", "path_loss_exponent = nan"),
                                    encoding="utf-8")
    (tmp / "bytes.toml").write_bytes(b"\xff\xfe[channel]\n")
    (tmp / "coincident.toml").write_text(PAPER_TOML.replace("[0.0, 180.0]]", "[-50.0, 180.0]]"), encoding="utf-8")
    (tmp / "hugeint.toml").write_text(PAPER_TOML.replace("max_power_dbm = 30.0", "max_power_dbm = 1" + "0" * 400),
                                      encoding="utf-8")
    (tmp / "digits.toml").write_text(PAPER_TOML.replace("max_power_dbm = 30.0", "max_power_dbm = " + "9" * 5000),
                                     encoding="utf-8")
    plan = uni / "plän.json"
    return [
        ("unicode-path-show", ["show", str(uni / "сценарий.toml")], None, "valid", None),
        ("unicode-out-mobile", ["mobile", str(uni / "сценарий.toml"), "--no-bound", "--scheme", "fhf-constant", "--duration", "41",
                                "--out", str(plan)], plan, "valid", None),
        ("nan-alpha", ["static", str(tmp / "alpha.toml")], None, "error", None),
        ("non-utf8", ["show", str(tmp / "bytes.toml")], None, "error", None),
        ("coincident-eves", ["show", str(tmp / "coincident.toml")], None, "error", None),
        ("duration-negative", ["mobile", "paper", "--no-bound", "--duration", "-41", "--scheme", "fhf-constant"], None, "error", None),
        ("huge-int-toml", ["show", str(tmp / "hugeint.toml")], None, "error", "BUG-1"),
        ("5000-digit-int-toml", ["show", str(tmp / "digits.toml")], None, "error", "BUG-3"),
        ("duration-1e308", ["mobile", "paper", "--no-bound", "--duration", "1e308", "--scheme", "fhf-constant"], None, "error",
         "BUG-2"),
    ]


_SUB_IDS = ["unicode-path-show", "unicode-out-mobile", "nan-alpha", "non-utf8", "coincident-eves",
            "duration-negative", "huge-int-toml", "5000-digit-int-toml", "duration-1e308"]


@pytest.mark.parametrize("case_id", _SUB_IDS)
def test_console_script(tmp_path, case_id):
    cases = {c[0]: c for c in subprocess_cases(tmp_path)}
    _, argv, out_file, expected, _ = cases[case_id]
    outcome = _subprocess_outcome(argv, out_file)
    assert outcome == expected, (outcome, BAD_EXAMPLES.get("cli-subprocess", [])[-1:])
    if out_file is not None:
        assert json.loads(out_file.read_text(encoding="utf-8"))["slots"] == 82
        assert not _tmp_leftovers(out_file.parent)


# --------------------------------------------------------------------------- #
# Regression tests for the bugs found by this campaign (all fixed)
# --------------------------------------------------------------------------- #
def _paper_with(section: str, key: str, value: Any) -> dict:
    data = copy.deepcopy(PAPER)
    data[section][key] = value
    return data


@pytest.mark.parametrize("section,key,value", [("uav", "max_power_dbm", 10**400),
                                               ("channel", "path_loss_exponent", -(10**400)),
                                               ("nodes", "receivers", [[10**400, 0.0]]),
                                               ("mission", "start_m", [2**1100, 0.0, 200.0])],
                         ids=["power", "alpha", "receivers", "start"])
def test_regression_huge_integer(section, key, value):
    assert classify_scenario_dict(_paper_with(section, key, value), "regressions") == "error"


@pytest.mark.parametrize("duration,slot", [(1e308, 0.5), (50.0, 5e-324), (1.0, 1e-310)])
def test_regression_duration_slot_overflow(duration, slot):
    data = _paper_with("mission", "duration_s", duration)
    data["mission"]["slot_s"] = slot
    assert classify_scenario_dict(data, "regressions") == "error"


@pytest.mark.parametrize("loader", ["scenario", "spec"])
def test_regression_tomllib_valueerror(tmp_path, loader):
    path = tmp_path / "digits.toml"
    if loader == "scenario":
        path.write_text(PAPER_TOML.replace("max_power_dbm = 30.0", "max_power_dbm = " + "9" * 5000), encoding="utf-8")
        assert classify_scenario_file(path, "regressions") == "error"
    else:
        path.write_text(QUICK_SPEC_PATH.read_text(encoding="utf-8").replace("seed = 7", "seed = " + "9" * 5000),
                        encoding="utf-8")
        assert classify_spec_file(path, "regressions") == "error"


# --------------------------------------------------------------------------- #
# Nightly campaigns: same properties, thousands of random inputs
# --------------------------------------------------------------------------- #
@nightly
@_settings(N_SCEN_DICT[1])
@given(scenario_dicts())
def test_nightly_fuzz_scenario_dict(data):
    _scenario_dict_body(data)


@nightly
@_settings(N_SCEN_TOML[1])
@given(payload=raw_files, name=st.sampled_from(UNICODE_NAMES))
def test_nightly_fuzz_scenario_toml(tmp_path_factory, payload, name):
    _scenario_toml_body(tmp_path_factory.mktemp("scen"), payload, name)


@nightly
@_settings(N_SPEC[1])
@given(spec_dicts())
def test_nightly_fuzz_spec_dict(data):
    _spec_body(data)


@nightly
@_settings(N_CLI[1])
@given(data=st.data(), scen_payload=toml_texts().map(lambda t: t.encode()) | st.just(PAPER_TOML.encode()),
       spec_data=spec_dicts())
def test_nightly_fuzz_cli_inprocess(tmp_path_factory, capsys, data, scen_payload, spec_data):
    _cli_body(tmp_path_factory.mktemp("cli"), capsys, data, scen_payload, spec_data)


@pytest.mark.parametrize("key", ["fixed_altitude_m", "min_separation_m"])
def test_regression_spec_huge_integer(key):
    data = copy.deepcopy(QUICK_SPEC)
    table = "solver" if key == "fixed_altitude_m" else "topologies"
    data[table][key] = 10**400
    assert classify_spec(data, campaign="regressions") == "error"
