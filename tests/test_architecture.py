"""The layering of the package (docs/architecture.md): imports only point down, and there is no cycle.

Every ``import`` / ``from ... import`` inside ``src/uav_secrecy`` is parsed, function-level ones included,
and mapped to the module it names. A module may import a module of a lower layer, or a module of its own
layer (e.g. the submodules of one package), as long as the module graph stays acyclic. A lazy import
inside a function is fine for a heavy dependency (CVXPY, matplotlib, the CLI's library modules), but it
must still point down: the test makes no exception for it.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "uav_secrecy"

#: lowest first; a name stands for the module or the package with all its submodules
LAYERS: list[list[str]] = [
    ["vocabulary", "validation", "fileio", "results", "progress", "interrupts", "lazy", "pools", "aot",
     "numba_cache"],
    ["channels", "propulsion", "motion", "scenario", "gains", "gains_jit", "power_kernels"],
    ["uav_secrecy"],                      # the package __init__ (lazy re-exports only)
    ["channel", "problem", "jamming", "plotting"],
    ["power", "trajectory"],
    ["initial", "static", "evaluation"],
    ["bounds"],
    ["global_init"],
    ["jamming_design"],
    ["mobile"],
    ["experiments", "studies"],
    ["explore"],
    ["cli"],
]


def _modules(src: Path = SRC) -> dict[str, Path]:
    out = {}
    for path in src.rglob("*.py"):
        parts = list(path.relative_to(src.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _imports(modules: dict[str, Path]) -> list[tuple[str, str, int, bool]]:
    """(importer, imported module, line, inside a function) for every in-package import."""
    edges = []
    for name, path in modules.items():
        is_pkg = path.name == "__init__.py"
        tree = ast.parse(path.read_text(encoding="utf-8"))

        def visit(node, in_function):
            for child in ast.iter_child_nodes(node):
                inner = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef))
                targets = []
                if isinstance(child, ast.ImportFrom):
                    if child.level:
                        base = name.split(".") if is_pkg else name.split(".")[:-1]
                        base = base[:len(base) - (child.level - 1)]
                        mod = ".".join(base + ([child.module] if child.module else []))
                    else:
                        mod = child.module or ""
                    if mod.split(".")[0] == "uav_secrecy":
                        subs = [f"{mod}.{a.name}" for a in child.names if f"{mod}.{a.name}" in modules]
                        targets = subs or [mod]
                elif isinstance(child, ast.Import):
                    targets = [a.name for a in child.names if a.name.split(".")[0] == "uav_secrecy"]
                edges.extend((name, t, child.lineno, in_function) for t in targets if t != name)
                visit(child, inner)

        visit(tree, False)
    return edges


def _rank(module: str) -> int:
    parts = module.split(".")
    key = parts[1] if len(parts) > 1 else parts[0]
    for i, layer in enumerate(LAYERS):
        if key in layer:
            return i
    raise AssertionError(f"module {module} is in no layer of tests/test_architecture.py; add it to LAYERS "
                         "(and to docs/architecture.md)")


def test_every_module_has_a_layer():
    for name in _modules():
        _rank(name)


def test_imports_point_down(src: Path = SRC):
    bad = [f"{a} (line {line}{', in a function' if lazy else ''}) imports {b}"
           for a, b, line, lazy in _imports(_modules(src)) if _rank(b) > _rank(a)]
    assert not bad, "upward imports:\n" + "\n".join(bad)


def test_no_import_cycles(src: Path = SRC):
    modules = _modules(src)
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for a, b, _, _ in _imports(modules):
        if b in graph:
            graph[a].add(b)
    # a package imports its submodules' names through __init__: a submodule importing its own package's
    # __init__ is the usual pattern (e.g. trajectory.fast -> trajectory); only real cycles count
    state: dict[str, int] = {}
    stack: list[str] = []

    def dfs(node):
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycle = stack[stack.index(nxt):] + [nxt]
                pytest.fail("import cycle: " + " -> ".join(cycle))
            if nxt not in state:
                dfs(nxt)
        stack.pop()
        state[node] = 2

    for m in sorted(graph):
        if m not in state:
            dfs(m)


def test_the_checker_finds_a_cycle_and_an_upward_import(tmp_path):
    """The checks can fail: a fake package with a cycle and an upward import is caught."""
    pkg = tmp_path / "uav_secrecy"
    (pkg / "trajectory").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "channel.py").write_text("def f():\n    from .mobile import x\n")   # upward, inside a function
    (pkg / "mobile.py").write_text("from .channel import f\n")
    (pkg / "trajectory" / "__init__.py").write_text("from . import fast\n")
    (pkg / "trajectory" / "fast.py").write_text("from .. import trajectory\nfrom . import reference\n")
    (pkg / "trajectory" / "reference.py").write_text("from .fast import g\n")
    with pytest.raises(AssertionError, match="channel .*in a function.* imports uav_secrecy.mobile"):
        test_imports_point_down(pkg)
    with pytest.raises(pytest.fail.Exception, match="import cycle"):
        test_no_import_cycles(pkg)
