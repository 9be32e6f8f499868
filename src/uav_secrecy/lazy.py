"""Names of a package imported on first use (PEP 562), so that importing the package stays cheap.

Example
-------
>>> getattr_ = lazy_attributes("uav_secrecy", {"PRESETS": "vocabulary"}, {})
>>> getattr_("PRESETS")[0]
'paper'
"""

from __future__ import annotations

from importlib import import_module
from typing import Any, Callable, Mapping, MutableMapping

__all__ = ["lazy_attributes"]


def lazy_attributes(package: str, table: Mapping[str, str],
                    namespace: MutableMapping[str, Any]) -> Callable[[str], Any]:
    """A module ``__getattr__`` for ``package``: ``name`` is imported from the submodule ``table[name]`` on
    first use and stored in ``namespace`` (the package's ``globals()``), so later look-ups are direct."""

    def __getattr__(name: str) -> Any:
        if name in table:
            value = getattr(import_module(f"{package}.{table[name]}"), name)
            namespace[name] = value
            return value
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    return __getattr__
