"""Channel models: one module per gain law, discovered here, compiled for the kernels by :mod:`.compiled`.

Every module of this package that defines ``MODEL`` (a :class:`~uav_secrecy.channels.base.ChannelModel`
subclass) and the primitives named in :data:`PRIMITIVES` is a channel model; its name is the module's with
``-`` for ``_`` (so the CLI lists the models from the file names, without importing NumPy).
:data:`MODELS` lists them in the order of their names, which gives each its ``code`` (the first entry of
its ``law`` record, how the compiled kernels tell the laws apart). Nothing else names a model: adding one
is adding its module (and its tests); ``docs/architecture.md`` has a worked example.

Example
-------
>>> [m.name for m in MODELS]
['free-space', 'probabilistic-los']
>>> model_class("probabilistic-los").__name__, code_of(model_class("free-space"))
('ProbabilisticLoS', 0)
"""

from __future__ import annotations

import importlib
import pkgutil

from .base import ChannelModel

__all__ = ["MODELS", "MODEL_NAMES", "PRIMITIVES", "ChannelModel", "code_of", "model_class", "model_modules"]

#: the functions every model module provides (``law`` record first; see :mod:`.base`)
PRIMITIVES: tuple[str, ...] = ("gain", "path_loss_terms", "log_gain_grad", "box_gain_range", "box_log_curvature",
                                "box_bounds")

_INFRASTRUCTURE = {"base", "compiled"}


def model_modules() -> list:
    """The model modules of this package, in the order of their models' names."""
    mods = []
    for info in pkgutil.iter_modules(__path__):
        if info.name.startswith("_") or info.name in _INFRASTRUCTURE:
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        if getattr(module, "MODEL", None) is not None:
            missing = [p for p in PRIMITIVES if not callable(getattr(module, p, None))]
            if missing:
                raise ImportError(f"channel model module {module.__name__} lacks {', '.join(missing)}")
            if module.MODEL.name != info.name.replace("_", "-"):
                raise ImportError(f"channel model {module.MODEL.name!r} must live in the module "
                                  f"{module.MODEL.name.replace('-', '_')}.py, not {info.name}.py")
            mods.append(module)
    return sorted(mods, key=lambda m: m.MODEL.name)


_MODULES = model_modules()
#: the model classes, in code order
MODELS: tuple[type[ChannelModel], ...] = tuple(m.MODEL for m in _MODULES)
for _code, _cls in enumerate(MODELS):
    _cls.code = _code
#: their names (``[channel] model = ...``)
MODEL_NAMES: tuple[str, ...] = tuple(m.name for m in MODELS)


def code_of(cls: type[ChannelModel]) -> int:
    """The code of a model class in the compiled kernels' dispatch (its place in :data:`MODELS`)."""
    return cls.code


def model_class(name: str) -> type[ChannelModel]:
    """The model class named ``name`` (``KeyError`` for an unknown name)."""
    return MODELS[MODEL_NAMES.index(name)] if name in MODEL_NAMES else {}[name]
