"""Errors that cross process boundaries (issue #29 item 1): every exception class of the package, raised in a
worker of a real process pool, arrives in the parent as the same class with the same message and fields."""

from __future__ import annotations

import importlib
import inspect
import pkgutil
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import pytest

import uav_secrecy


def _package_error_classes() -> dict[str, type]:
    """Every exception class defined in a module of the package (imported to find them)."""
    found = {}
    for info in pkgutil.walk_packages(uav_secrecy.__path__, "uav_secrecy."):
        if info.name.rsplit(".", 1)[-1].startswith("_aot_kernels"):
            continue
        module = importlib.import_module(info.name)
        for _, obj in inspect.getmembers(module, inspect.isclass):
            if issubclass(obj, BaseException) and obj.__module__ == info.name:
                found[f"{obj.__module__}.{obj.__qualname__}"] = obj
    return found


def _samples() -> dict[str, BaseException]:
    """One instance of each error class, with non-default fields (a default would hide a lost field)."""
    from uav_secrecy.experiments.cases import CasesInterrupted
    from uav_secrecy.explore.server import _BadRequest
    from uav_secrecy.initial import MissionInfeasibleError
    from uav_secrecy.validation import ScenarioError

    return {
        "uav_secrecy.validation.ScenarioError": ScenarioError("nodes.receivers", "is empty; give one [x, y]"),
        "uav_secrecy.initial.MissionInfeasibleError": MissionInfeasibleError(
            "200 m is outside [250, 300] m; choose a fixed altitude inside the window", key="fixed_altitude_m"),
        "uav_secrecy.experiments.cases.CasesInterrupted": CasesInterrupted(3, 10, Path("/tmp/cache"), phase="figures"),
        "uav_secrecy.explore.server._BadRequest": _BadRequest("request body is too large", 413),
    }


def _raise(name: str) -> None:  # runs in the worker process
    raise _samples()[name]


def _fields(exc: BaseException) -> dict:
    return {"type": type(exc), "str": str(exc), "args": exc.args, **vars(exc)}


def test_every_error_class_has_a_sample():
    assert sorted(_package_error_classes()) == sorted(_samples()), "add the new error class to _samples()"


@pytest.mark.parametrize("name", sorted(_samples()))
def test_errors_cross_a_process_pool_intact(name):
    expected = _samples()[name]
    with ProcessPoolExecutor(max_workers=1) as pool:
        with pytest.raises(type(expected)) as info:
            pool.submit(_raise, name).result(timeout=120)
    assert _fields(info.value) == _fields(expected)
