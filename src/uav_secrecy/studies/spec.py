"""Study specs: a TOML file that names many mobile-UAV cases, validated before any work starts.

Format
------
.. code-block:: toml

    [study]
    name = "random-topologies"     # label in the store (default: the file's stem)
    base = "paper"                 # preset name or scenario TOML path (relative to the spec file)
    schemes = ["proposed", "2d", "fhf-adaptive", "fhf-constant"]   # default: all four
    modes = ["non-colluding", "colluding"]                          # default: the base scenario's mode
    methods = ["fast"]                                              # default: ["reference"]
    # solver = "uav_secrecy.mobile:solve_mobile"   # "module:function", same signature (advanced / tests)
    # check_feasibility = true                     # reject too-short missions up front (default true)

    [solver]                       # optional keyword arguments of solve_mobile (part of the case key)
    fixed_altitude_m = 200.0       # altitude of the "2d" scheme
    # max_iterations = 200, tol = 1e-4, solver = "CLARABEL"
    # init = "fhf"                 # the AO's start (default "multistart"; "fhf" is the paper's)

    [grid]                         # optional; cartesian product over any dotted scenario key
    "mission.duration_s" = [40.0, 50.0, 60.0]
    "uav.max_power_dbm" = [20.0, 30.0]
    "mission.slot_s" = [1.0]       # a one-value grid is an override of the base scenario

    [topologies]                   # optional; random GR/eavesdropper placements
    count = 200                    # topologies per (receivers, eavesdroppers) pair
    seed = 1
    region_m = [[-500.0, 500.0], [-200.0, 600.0]]   # [x_min, x_max], [y_min, y_max]
    receivers = 3                  # K (an integer or a list of integers to sweep K)
    eavesdroppers = [1, 2]         # J (an integer or a list; 0 allowed)
    min_separation_m = 30.0        # between any two ground nodes
    # min_receiver_separation_m = 50.0        # optional overrides per pair type
    # min_eavesdropper_separation_m = 10.0
    # min_receiver_eavesdropper_m = 60.0

Cases are the cartesian product topologies x grid points x modes x schemes x methods, in that order
(methods vary fastest). Everything is deterministic from the spec: topology ``i`` of a given
``(K, J)`` is drawn by rejection sampling from ``numpy.random.default_rng(SeedSequence(seed,
spawn_key=(K, J, i)))``, so it does not depend on ``count`` or on the other grids, and the same
topology is shared by every mode, scheme, method and grid point (matched comparisons).

Case identity (the store's UNIQUE key) is a hash of the full scenario dict, scheme, mode, method,
solver and solver options, and the package version: a rerun skips exactly the finished cases.

Bad specs (unknown tables or keys, empty grids, unknown schemes/modes, invalid scenario values at a
grid point, impossible separations, too-short missions) raise :class:`ScenarioError` with a one-line
``key: problem; fix`` message before any case runs.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from .. import __version__
from ..scenario import Scenario, ScenarioError, load_scenario
from ..validation import check_choice, did_you_mean
from ..vocabulary import DEFAULT_2D_ALTITUDE_M, EAVESDROPPER_MODES, INIT_CHOICES, METHODS, PRESETS
from ..vocabulary import SCHEMES as _SCHEMES
from ..scenario import finite_number as _finite_number

__all__ = [
    "DEFAULT_SOLVER",
    "SCHEMES",
    "StudyCase",
    "StudySpec",
    "TopologySpec",
    "case_key",
    "draw_topology",
    "expand_cases",
    "load_spec",
    "parse_spec",
]

SCHEMES: tuple[str, ...] = _SCHEMES
DEFAULT_SOLVER = "uav_secrecy.mobile:solve_mobile"
KNOWN_METHODS: tuple[str, ...] = METHODS
MAX_CASES = 1_000_000

_STUDY_KEYS = {"name", "base", "schemes", "modes", "methods", "solver", "check_feasibility", "description"}
_TOPOLOGY_KEYS = {"count", "seed", "region_m", "receivers", "eavesdroppers", "min_separation_m",
                  "min_receiver_separation_m", "min_eavesdropper_separation_m", "min_receiver_eavesdropper_m",
                  "max_attempts"}
_SOLVER_KEYS = {"fixed_altitude_m", "max_iterations", "tol", "solver", "init"}
_TABLES = {"study", "grid", "topologies", "solver", "meta"}
_HEX_PACKING = math.pi / (2.0 * math.sqrt(3.0))  # densest packing of equal discs in the plane


# --------------------------------------------------------------------------- #
# Data
# --------------------------------------------------------------------------- #
@dataclass(frozen=True)
class TopologySpec:
    """Random placement of K receivers and J eavesdroppers in a rectangle with minimum separations."""

    count: int
    seed: int
    region_m: tuple[tuple[float, float], tuple[float, float]]
    receivers: tuple[int, ...]
    eavesdroppers: tuple[int, ...]
    sep_rr: float
    sep_ee: float
    sep_re: float
    max_attempts: int = 200

    @property
    def pairs(self) -> list[tuple[int, int]]:
        return [(k, j) for k in self.receivers for j in self.eavesdroppers]


@dataclass(frozen=True)
class StudySpec:
    """A parsed, validated study spec (see the module docstring for the TOML format)."""

    name: str
    base: Scenario
    base_label: str
    schemes: tuple[str, ...]
    modes: tuple[str, ...]
    methods: tuple[str, ...]
    grid: tuple[tuple[str, tuple[Any, ...]], ...]
    topologies: TopologySpec | None
    solver: str = DEFAULT_SOLVER
    solver_options: tuple[tuple[str, Any], ...] = ()
    check_feasibility: bool = True
    source: str | None = field(default=None, compare=False)
    raw: Mapping[str, Any] = field(default_factory=dict, compare=False, repr=False)

    @property
    def grid_keys(self) -> list[str]:
        return [k for k, _ in self.grid]

    @property
    def swept_keys(self) -> list[str]:
        """Keys that take more than one value (grid keys, plus topology.receivers/eavesdroppers)."""
        keys = [k for k, v in self.grid if len(v) > 1]
        if self.topologies is not None:
            if len(self.topologies.receivers) > 1:
                keys.append("topology.receivers")
            if len(self.topologies.eavesdroppers) > 1:
                keys.append("topology.eavesdroppers")
        return keys

    @property
    def num_cases(self) -> int:
        n = math.prod(len(v) for _, v in self.grid) * len(self.schemes) * len(self.modes) * len(self.methods)
        if self.topologies is not None:
            n *= self.topologies.count * len(self.topologies.pairs)
        return n

    def to_dict(self) -> dict[str, Any]:
        """JSON-able description (stored with the study)."""
        return {
            "name": self.name, "base": self.base_label, "schemes": list(self.schemes), "modes": list(self.modes),
            "methods": list(self.methods), "grid": {k: list(v) for k, v in self.grid},
            "topologies": None if self.topologies is None else {
                "count": self.topologies.count, "seed": self.topologies.seed,
                "region_m": [list(r) for r in self.topologies.region_m],
                "receivers": list(self.topologies.receivers), "eavesdroppers": list(self.topologies.eavesdroppers),
                "min_receiver_separation_m": self.topologies.sep_rr,
                "min_eavesdropper_separation_m": self.topologies.sep_ee,
                "min_receiver_eavesdropper_m": self.topologies.sep_re,
            },
            "solver": self.solver, "solver_options": dict(self.solver_options),
            "swept_keys": self.swept_keys, "num_cases": self.num_cases, "base_scenario": self.base.to_dict(),
        }


@dataclass(frozen=True)
class StudyCase:
    """One case: a full scenario plus scheme, mode, method. Picklable and JSON-friendly.

    ``labels`` identifies the case inside its study: ``topology`` (index or None), ``receivers``,
    ``eavesdroppers`` (K, J) and ``params`` (the grid values, dotted key -> value).
    """

    key: str
    scenario_json: str = field(repr=False)
    scheme: str
    mode: str
    method: str
    solver: str = DEFAULT_SOLVER
    solver_options: tuple[tuple[str, Any], ...] = ()
    topology: int | None = None
    receivers: int = 0
    eavesdroppers: int = 0
    params: tuple[tuple[str, Any], ...] = ()
    ordinal: int = 0

    @property
    def label(self) -> str:
        parts = [self.scheme, self.mode, self.method]
        if self.topology is not None:
            parts.append(f"topo {self.topology} (K={self.receivers}, J={self.eavesdroppers})")
        parts += [f"{k}={v}" for k, v in self.params]
        return " ".join(parts)

    def scenario(self) -> Scenario:
        return Scenario.from_dict(json.loads(self.scenario_json), name="study-case")


def case_key(scenario_dict: Mapping[str, Any], scheme: str, mode: str, method: str, solver: str = DEFAULT_SOLVER,
             solver_options: Mapping[str, Any] | None = None, version: str = __version__) -> str:
    """Content hash identifying a case (24 hex digits)."""
    blob = json.dumps({"scenario": scenario_dict, "scheme": scheme, "mode": mode, "method": method,
                       "solver": solver, "options": dict(sorted((solver_options or {}).items())),
                       "version": version}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:24]


# --------------------------------------------------------------------------- #
# Parsing
# --------------------------------------------------------------------------- #
def load_spec(path: str | Path) -> StudySpec:
    """Read and validate a study spec TOML file; raises :class:`ScenarioError` (one line)."""
    path = Path(path)
    if not path.exists():
        raise ScenarioError(None, f"study spec '{path}' does not exist; check the path, or write an example with "
                                  "`uav-secrecy sweep --example quick > study.toml`")
    if path.is_dir():
        raise ScenarioError(None, f"'{path}' is a directory; give a study spec .toml file")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise ScenarioError(None, f"study spec '{path}' is not UTF-8 text; save it as UTF-8 TOML") from None
    except (tomllib.TOMLDecodeError, ValueError) as exc:  # ValueError: huge integers
        raise ScenarioError(None, f"study spec '{path}' is not valid TOML ({exc}); fix the syntax") from None
    return parse_spec(data, base_dir=path.parent, default_name=path.stem, source=str(path))


def _unknown(key: str, allowed: Sequence[str], what: str = "key") -> str:
    hint = did_you_mean(key, allowed) or f"allowed: {', '.join(sorted(allowed))}"
    return f"unknown {what}; {hint}"


def _str_list(value: Any, key: str, allowed: Sequence[str] | None, default: Sequence[str]) -> tuple[str, ...]:
    if value is None:
        return tuple(default)
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise ScenarioError(key, f"expected a list of strings, got {value!r:.60}; write e.g. {list(default)!r}")
    if not value:
        raise ScenarioError(key, f"is empty; give at least one value, e.g. {list(default)!r}")
    if allowed is not None:
        for v in value:
            if v not in allowed:
                raise ScenarioError(key, f"{_unknown(v, allowed, 'value ' + repr(v))}")
    if len(set(value)) != len(value):
        raise ScenarioError(key, f"has duplicates {value!r}; list each value once")
    return tuple(value)


def _int(value: Any, key: str, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ScenarioError(key, f"expected an integer, got {value!r:.40}; write a whole number")
    if not lo <= value <= hi:
        raise ScenarioError(key, f"{value} is outside [{lo}, {hi}]; choose a value in range")
    return int(value)


def _float(value: Any, key: str, lo: float = -math.inf, hi: float = math.inf) -> float:
    v = _finite_number(value, key, "a finite number")  # same type/overflow/finiteness rules as scenarios
    if not lo <= v <= hi:
        raise ScenarioError(key, f"{v:g} is outside [{lo:g}, {hi:g}]; choose a value in range")
    return v


def _int_list(value: Any, key: str, lo: int, hi: int) -> tuple[int, ...]:
    values = value if isinstance(value, list) else [value]
    if not values:
        raise ScenarioError(key, "is empty; give an integer or a non-empty list of integers")
    out = tuple(_int(v, key, lo, hi) for v in values)
    if len(set(out)) != len(out):
        raise ScenarioError(key, f"has duplicates {list(out)}; list each value once")
    return out


def parse_spec(data: Mapping[str, Any], *, base_dir: str | Path = ".", default_name: str = "study",
               source: str | None = None) -> StudySpec:
    """Validate a spec mapping (the parsed TOML). Expands every case once to validate it."""
    if not isinstance(data, Mapping):
        raise ScenarioError(None, "study spec must be a TOML document with a [study] table")
    for table in data:
        if table not in _TABLES:
            raise ScenarioError(str(table), _unknown(str(table), sorted(_TABLES), "table"))
        if not isinstance(data[table], Mapping):
            raise ScenarioError(str(table), f"must be a table [{table}], got {type(data[table]).__name__}")
    if "study" not in data:
        raise ScenarioError("study", "missing table; add [study] with base = \"paper\" (or a scenario file)")
    st = data["study"]
    for key in st:
        if key not in _STUDY_KEYS:
            raise ScenarioError(f"study.{key}", _unknown(key, sorted(_STUDY_KEYS)))

    name = st.get("name", default_name)
    if not isinstance(name, str) or not name.strip():
        raise ScenarioError("study.name", f"expected a non-empty string, got {name!r:.40}")
    base_label, base = _parse_base(st, base_dir)

    schemes = _str_list(st.get("schemes"), "study.schemes", SCHEMES, SCHEMES)
    modes = _str_list(st.get("modes"), "study.modes", EAVESDROPPER_MODES, (base.eavesdropper_mode,))
    methods = _str_list(st.get("methods"), "study.methods", None, ("reference",))
    for m in methods:
        if not m.replace("-", "").replace("_", "").isalnum():
            raise ScenarioError("study.methods", f"invalid method name {m!r}; use e.g. 'reference' or 'fast'")
    solver = _parse_solver(st, methods)
    check = st.get("check_feasibility", True)
    if not isinstance(check, bool):
        raise ScenarioError("study.check_feasibility", f"expected true or false, got {check!r:.40}")

    solver_options = _parse_solver_options(data.get("solver", {}), solver)

    grid = _parse_grid(data, base)

    topologies = _parse_topologies(data["topologies"]) if "topologies" in data else None

    spec = StudySpec(name=name.strip(), base=base, base_label=base_label, schemes=schemes, modes=modes,
                     methods=methods, grid=tuple(grid), topologies=topologies, solver=solver,
                     solver_options=tuple(sorted(solver_options.items())), check_feasibility=check,
                     source=source, raw=dict(data))
    if spec.num_cases > MAX_CASES:
        raise ScenarioError("grid", f"the spec expands to {spec.num_cases} cases (max {MAX_CASES}); shrink the grids")
    expand_cases(spec)  # validates every grid point and topology now, before any work
    return spec


def _parse_base(st: Mapping[str, Any], base_dir: str | Path) -> tuple[str, Scenario]:
    """``study.base``: a preset name or a scenario file (relative to the spec), with a [mission] table."""
    base_label = st.get("base", "paper")
    if not isinstance(base_label, str) or not base_label:
        raise ScenarioError("study.base", f"expected a preset name ({', '.join(PRESETS)}) or a scenario file path")
    try:
        if base_label in PRESETS:
            base = load_scenario(base_label)
        else:
            base_path = Path(base_label)
            if not base_path.is_absolute():
                base_path = Path(base_dir) / base_path
            base = load_scenario(base_path)
    except ScenarioError as exc:
        raise ScenarioError("study.base", str(exc)) from None
    if base.mission is None:
        raise ScenarioError("study.base", f"scenario '{base_label}' has no [mission] table; studies solve the mobile "
                                          "problem, add a [mission] table")
    return base_label, base


def _parse_solver(st: Mapping[str, Any], methods: Sequence[str]) -> str:
    """``study.solver`` (``module:function``, importable) and the availability of the methods it will run."""
    solver = st.get("solver", DEFAULT_SOLVER)
    if not isinstance(solver, str) or solver.count(":") != 1 or not all(solver.split(":")):
        raise ScenarioError("study.solver", f"expected 'module:function', got {solver!r:.60}")
    if solver != DEFAULT_SOLVER:
        import importlib

        module, _, func = solver.partition(":")
        try:
            if not callable(getattr(importlib.import_module(module), func, None)):
                raise ImportError(f"no function {func!r} in {module}")
        except ImportError as exc:
            raise ScenarioError("study.solver", f"cannot import {solver!r} ({exc}); check the module path "
                                                "and PYTHONPATH") from None
    if solver == DEFAULT_SOLVER:
        try:
            from ..mobile import available_methods
        except ImportError:  # pragma: no cover - mobile.py is part of the package
            available_methods = None
        if available_methods is not None:
            known = available_methods()
            for m in methods:
                if m not in known:
                    raise ScenarioError("study.methods", f"method {m!r} is not available; use one of "
                                                         f"{', '.join(known)}")
    return solver


def _parse_solver_options(table: Mapping[str, Any], solver: str) -> dict[str, Any]:
    """``[solver]``: keyword arguments of ``solve_mobile`` (any keys for a custom solver)."""
    solver_options: dict[str, Any] = {}
    for key, value in table.items():
        if key not in _SOLVER_KEYS and solver == DEFAULT_SOLVER:
            raise ScenarioError(f"solver.{key}", _unknown(key, sorted(_SOLVER_KEYS)))
        if isinstance(value, (dict, list)) and key in _SOLVER_KEYS:
            raise ScenarioError(f"solver.{key}", f"expected a scalar, got {value!r:.40}")
        solver_options[key] = value
    if "init" in solver_options:   # the AO's start: multistart (default), fhf (the paper's), global, best
        solver_options["init"] = check_choice("solver.init", solver_options["init"], INIT_CHOICES)
    if "fixed_altitude_m" in solver_options:
        solver_options["fixed_altitude_m"] = _float(solver_options["fixed_altitude_m"], "solver.fixed_altitude_m",
                                                    0.0, 1e7)
    return solver_options


def _parse_grid(data: Mapping[str, Any], base: Scenario) -> list[tuple[str, tuple[Any, ...]]]:
    """``[grid]``: dotted scenario keys, each with a non-empty list of distinct values valid for the base."""
    grid: list[tuple[str, tuple[Any, ...]]] = []
    for key, values in data.get("grid", {}).items():
        gkey = f"grid.\"{key}\""
        parts = key.split(".")
        if key == "nodes.eavesdropper_mode":
            raise ScenarioError(gkey, "sweep the eavesdropper mode with study.modes instead")
        if "topologies" in data and key in ("nodes.receivers", "nodes.eavesdroppers"):
            raise ScenarioError(gkey, "conflicts with [topologies], which places the nodes; remove one of them")
        if len(parts) != 2:
            raise ScenarioError(gkey, "expected a dotted scenario key 'section.key', e.g. \"mission.duration_s\"")
        if not isinstance(values, list):
            raise ScenarioError(gkey, f"expected a list of values, got {values!r:.40}; write e.g. [{values!r:.20}]")
        if not values:
            raise ScenarioError(gkey, "is an empty grid; give at least one value")
        canon = [json.dumps(v, sort_keys=True) for v in values]
        if len(set(canon)) != len(canon):
            raise ScenarioError(gkey, f"has duplicate values {values!r:.60}; list each value once")
        owners = _channel_key_owners(key)
        models = data.get("grid", {}).get("channel.model", [base.channel.model])
        fix: dict[str, Any] = {}
        if owners and base.channel.model not in owners:
            # a key of one channel model (e.g. channel.environment): validated with a swept model that has it,
            # and applied only at the grid points of such a model (expand_cases)
            usable = [m for m in models if m in owners] if isinstance(models, list) else []
            if not usable:
                raise ScenarioError(gkey, f"is a key of model {' or '.join(map(repr, sorted(owners)))}; sweep "
                                          f"\"channel.model\" including it, or set it in the base scenario")
            fix = {"channel.model": usable[0]}
        try:  # validates the key (unknown keys get a did-you-mean hint) and each value on its own
            for v in values:
                base.with_overrides({**fix, key: v})
        except ScenarioError as exc:
            raise ScenarioError(gkey, str(exc)) from None
        grid.append((key, tuple(values)))
    return grid


def _channel_key_owners(key: str) -> set[str]:
    """The channel models whose own scenario key ``key`` is (``"channel.environment"`` -> the PLoS model);
    empty for every other key."""
    section, _, name = key.partition(".")
    if section != "channel":
        return set()
    from ..channels import MODELS

    return {m.name for m in MODELS if name in m.config_keys}


def _applicable(base: Scenario, params: tuple[tuple[str, Any], ...]) -> tuple[tuple[str, Any], ...]:
    """The grid point's overrides with every key of another channel model than the point's set to None (not
    applied: a free-space point of a grid over models and environments is one case, not one per environment)."""
    model = dict(params).get("channel.model", base.channel.model)
    return tuple((k, None if (owners := _channel_key_owners(k)) and model not in owners else v) for k, v in params)


def _parse_topologies(tp: Mapping[str, Any]) -> TopologySpec:
    for key in tp:
        if key not in _TOPOLOGY_KEYS:
            raise ScenarioError(f"topologies.{key}", _unknown(key, sorted(_TOPOLOGY_KEYS)))
    for key in ("count", "region_m", "receivers"):
        if key not in tp:
            raise ScenarioError(f"topologies.{key}", f"missing; add {key} to [topologies]")
    count = _int(tp["count"], "topologies.count", 1, 1_000_000)
    seed = _int(tp.get("seed", 0), "topologies.seed", 0, 2**63 - 1)
    region = tp["region_m"]
    if (not isinstance(region, list) or len(region) != 2
            or not all(isinstance(r, list) and len(r) == 2 for r in region)):
        raise ScenarioError("topologies.region_m", f"expected [[x_min, x_max], [y_min, y_max]], got {region!r:.60}")
    (x0, x1), (y0, y1) = [[_float(v, "topologies.region_m", -1e7, 1e7) for v in r] for r in region]
    if not (x1 > x0 and y1 > y0):
        raise ScenarioError("topologies.region_m", f"[[{x0:g}, {x1:g}], [{y0:g}, {y1:g}]] is empty; "
                                                   "each range needs min < max")
    ks = _int_list(tp["receivers"], "topologies.receivers", 1, 1000)
    js = _int_list(tp.get("eavesdroppers", 0), "topologies.eavesdroppers", 0, 1000)
    sep = _float(tp.get("min_separation_m", 0.0), "topologies.min_separation_m", 0.0, 1e7)
    sep_rr = _float(tp.get("min_receiver_separation_m", sep), "topologies.min_receiver_separation_m", 0.0, 1e7)
    sep_ee = _float(tp.get("min_eavesdropper_separation_m", sep), "topologies.min_eavesdropper_separation_m", 0.0, 1e7)
    sep_re = _float(tp.get("min_receiver_eavesdropper_m", sep), "topologies.min_receiver_eavesdropper_m", 0.0, 1e7)
    attempts = _int(tp.get("max_attempts", 200), "topologies.max_attempts", 1, 100_000)
    spec = TopologySpec(count, seed, ((x0, x1), (y0, y1)), ks, js, sep_rr, sep_ee, sep_re, attempts)
    for k, j in spec.pairs:
        _check_packing(spec, k, j)
    return spec


def _check_packing(spec: TopologySpec, k: int, j: int) -> None:
    """Fail fast when the separations cannot possibly fit: discs of diameter s around each node must
    pack into the region grown by s/2 (density at most pi/(2 sqrt 3)); also each separation must fit
    across the region's diagonal."""
    (x0, x1), (y0, y1) = spec.region_m
    w, h = x1 - x0, y1 - y0
    diag = math.hypot(w, h)
    checks = [("min_receiver_separation_m", k, spec.sep_rr), ("min_eavesdropper_separation_m", j, spec.sep_ee)]
    for name, n, s in checks:
        if n >= 2 and s > diag:
            raise ScenarioError(f"topologies.{name}", f"{s:g} m exceeds the region diagonal {diag:.1f} m, so {n} nodes "
                                                      "cannot be placed; lower the separation or enlarge region_m")
        if n >= 2 and s > 0 and n * math.pi * s * s / 4 > _HEX_PACKING * (w + s) * (h + s):
            raise ScenarioError(f"topologies.{name}", f"{n} nodes {s:g} m apart cannot fit in the {w:g} m x {h:g} m "
                                                      "region (disc packing bound); lower the separation, enlarge "
                                                      "region_m or place fewer nodes")
    if k >= 1 and j >= 1 and spec.sep_re > diag:
        raise ScenarioError("topologies.min_receiver_eavesdropper_m",
                            f"{spec.sep_re:g} m exceeds the region diagonal {diag:.1f} m; lower it or enlarge region_m")
    s_all = min(spec.sep_rr, spec.sep_ee, spec.sep_re) if (k and j) else (spec.sep_rr if k >= 2 else spec.sep_ee)
    n = k + j
    if n >= 2 and s_all > 0 and n * math.pi * s_all * s_all / 4 > _HEX_PACKING * (w + s_all) * (h + s_all):
        raise ScenarioError("topologies.min_separation_m",
                            f"{n} nodes at least {s_all:g} m apart cannot fit in the {w:g} m x {h:g} m region "
                            "(disc packing bound); lower the separations, enlarge region_m or place fewer nodes")


def draw_topology(spec: TopologySpec, k: int, j: int, index: int) -> tuple[np.ndarray, np.ndarray]:
    """Receivers (k, 2) and eavesdroppers (j, 2) of topology ``index``: sequential rejection sampling
    (each node redrawn until it respects every separation to the nodes already placed; the whole
    topology restarts after ``max_attempts`` failed draws of one node, at most ``max_attempts``
    times). Raises :class:`ScenarioError` when no placement is found."""
    rng = np.random.default_rng(np.random.SeedSequence(spec.seed, spawn_key=(k, j, index)))
    (x0, x1), (y0, y1) = spec.region_m
    lo, hi = np.array([x0, y0]), np.array([x1, y1])
    kinds = [0] * k + [1] * j
    sep = np.array([[spec.sep_rr, spec.sep_re], [spec.sep_re, spec.sep_ee]])
    for _restart in range(spec.max_attempts):
        placed = np.empty((k + j, 2))
        ok = True
        for i, kind in enumerate(kinds):
            need = sep[kind, kinds[:i]] if i else np.empty(0)
            for _try in range(spec.max_attempts):
                cand = rng.uniform(lo, hi)
                if i == 0 or np.all(np.hypot(*(placed[:i] - cand).T) >= need):
                    placed[i] = cand
                    break
            else:
                ok = False
                break
        if ok:
            placed = np.round(placed, 6)
            return placed[:k], placed[k:]
    raise ScenarioError("topologies.min_separation_m",
                        f"could not place {k} receivers and {j} eavesdroppers with the required separations in the "
                        f"region after {spec.max_attempts} restarts (topology {index}); the separations are too "
                        "tight for region_m: lower them or enlarge the region")


# --------------------------------------------------------------------------- #
# Expansion
# --------------------------------------------------------------------------- #
def expand_cases(spec: StudySpec) -> list[StudyCase]:
    """Every case of the spec, in a deterministic order; raises :class:`ScenarioError` on a bad point."""
    topo_list: list[tuple[int | None, int, int, Any]] = []
    if spec.topologies is None:
        topo_list.append((None, spec.base.nodes.num_receivers, spec.base.nodes.num_eavesdroppers, None))
    else:
        for k, j in spec.topologies.pairs:
            for i in range(spec.topologies.count):
                topo_list.append((i, k, j, draw_topology(spec.topologies, k, j, i)))
    grid_keys = [k for k, _ in spec.grid]
    grid_points = list(itertools.product(*[v for _, v in spec.grid])) if spec.grid else [()]
    options = dict(spec.solver_options)
    fixed_alt = options.get("fixed_altitude_m", DEFAULT_2D_ALTITUDE_M)
    feas_cache: dict[tuple[str, bool], None] = {}
    cases: list[StudyCase] = []
    seen: set[str] = set()
    for topo, k, j, nodes in topo_list:
        base = spec.base
        if nodes is not None:
            try:
                base = base.with_overrides({"nodes.receivers": nodes[0].tolist(),
                                            "nodes.eavesdroppers": nodes[1].tolist()})
            except ScenarioError as exc:
                raise ScenarioError("topologies", f"topology {topo} (K={k}, J={j}): {exc}") from None
        for point in grid_points:
            params = _applicable(base, tuple(zip(grid_keys, point)))
            try:
                scen = base.with_overrides({k: v for k, v in params if v is not None}) if params else base
            except ScenarioError as exc:
                where = ", ".join(f"{a}={b!r}" for a, b in params)
                raise ScenarioError("grid", f"at {where}: {exc}") from None
            for mode in spec.modes:
                sc_mode = scen.with_mode(mode)
                sdict = sc_mode.to_dict()
                sjson = json.dumps(sdict, sort_keys=True, separators=(",", ":"))
                if spec.check_feasibility:
                    _check_feasible(sc_mode, spec.schemes, fixed_alt, params, feas_cache)
                for scheme in spec.schemes:
                    for method in spec.methods:
                        key = case_key(sdict, scheme, mode, method, spec.solver, options)
                        if key in seen:  # e.g. a grid value equal to the topology's own value
                            continue
                        seen.add(key)
                        cases.append(StudyCase(key=key, scenario_json=sjson, scheme=scheme, mode=mode, method=method,
                                               solver=spec.solver, solver_options=spec.solver_options, topology=topo,
                                               receivers=k, eavesdroppers=j, params=params, ordinal=len(cases)))
    return cases


def _check_feasible(scen: Scenario, schemes: Sequence[str], fixed_alt: float, params, cache) -> None:
    """Mission feasibility depends only on the mission/uav tables, so cache on them."""
    try:
        from ..initial import check_feasibility
    except ImportError:  # pragma: no cover - initial.py is part of the package
        return
    d = scen.to_dict()
    sig = json.dumps({"mission": d["mission"], "uav": d["uav"]}, sort_keys=True)
    for fixed in sorted({s == "2d" for s in schemes}):
        if (sig, fixed) in cache:
            continue
        try:
            check_feasibility(scen, fixed_altitude_m=fixed_alt if fixed else None)
        except ScenarioError as exc:
            where = ", ".join(f"{a}={b!r}" for a, b in params) or "the base scenario"
            scheme = " for the 2d scheme" if fixed else ""
            raise ScenarioError("grid" if params else "study.base",
                                f"mission infeasible{scheme} at {where}: {exc}") from None
        cache[(sig, fixed)] = None
