"""The channel models' primitives compiled for the numba kernels, dispatched on the ``law`` record's code.

Each name below is one primitive of :data:`uav_secrecy.channels.PRIMITIVES`: a chain of inlined branches
``if law[0] == code: <that model's function>`` built from the registry (:data:`uav_secrecy.channels.MODELS`)
when this module is imported, so the kernels (``trajectory.fast_kernels``, ``trajectory.fast_ipm``,
``bounds.rewards``) never name a model, and a new model module is picked up without editing this file. The
last model of the chain takes every code not matched before it; the codes come from the registry that
built the chain (``ChannelModel.law``), and the compiled module's name is a digest of every source it holds,
channel modules included (:mod:`uav_secrecy.aot`).

Example
-------
>>> import numpy as np
>>> from uav_secrecy.channels.free_space import FreeSpace
>>> float(gain(FreeSpace(2.0, 1e11).law(), 0.0, 100.0))
10000000.0
"""

from __future__ import annotations

import types

from numba import njit

from . import PRIMITIVES, model_modules

__all__ = list(PRIMITIVES)


def _inline(fn):
    return njit(cache=True, inline="always", error_model="numpy")(fn)


def _called(fn):
    return njit(cache=True, error_model="numpy")(fn)


def _chain2(fns, code: int = 0):
    """``f(law, s, z)`` dispatching to ``fns[law[0]]`` (compiled functions)."""
    first = fns[0]
    if len(fns) == 1:
        return first
    rest = _chain2(fns[1:], code + 1)
    me = float(code)

    def dispatch(law, s, z):
        if law[0] == me:
            return first(law, s, z)
        return rest(law, s, z)

    return _inline(dispatch)


def _chain4(fns, code: int = 0):
    """``f(law, s_near, s_far, z_lo, z_hi)`` dispatching to ``fns[law[0]]`` (compiled functions)."""
    first = fns[0]
    if len(fns) == 1:
        return first
    rest = _chain4(fns[1:], code + 1)
    me = float(code)

    def dispatch(law, s_near, s_far, z_lo, z_hi):
        if law[0] == me:
            return first(law, s_near, s_far, z_lo, z_hi)
        return rest(law, s_near, s_far, z_lo, z_hi)

    return _inline(dispatch)


def _compiled_functions(module) -> dict:
    """Every plain function defined in ``module``, compiled (inlined), in a namespace where the module's
    functions call each other's compiled copies: the module itself stays plain Python (NumPy users of the
    models never load numba), its primitives' helpers are compiled with them."""
    namespace = dict(vars(module))
    local = [name for name, fn in namespace.items()
             if isinstance(fn, types.FunctionType) and fn.__module__ == module.__name__]
    # a model whose primitives are long (transcendental functions, interval logic) keeps some out of line
    # (``INLINE_PRIMITIVES``, the names that stay inline; default all): inlined at every call site of every
    # kernel they would bloat the kernels' code for the other models too
    inline = getattr(module, "INLINE_PRIMITIVES", PRIMITIVES)
    for name in local:
        fn = namespace[name]
        copy = types.FunctionType(fn.__code__, namespace, name, fn.__defaults__, fn.__closure__)
        namespace[name] = (_inline if name in inline or name not in PRIMITIVES else _called)(copy)
    return namespace


_COMPILED = [_compiled_functions(m) for m in model_modules()]
gain = _chain2([c["gain"] for c in _COMPILED])
path_loss_terms = _chain2([c["path_loss_terms"] for c in _COMPILED])
log_gain_grad = _chain2([c["log_gain_grad"] for c in _COMPILED])
box_gain_range = _chain4([c["box_gain_range"] for c in _COMPILED])
box_log_curvature = _chain4([c["box_log_curvature"] for c in _COMPILED])
box_bounds = _chain4([c["box_bounds"] for c in _COMPILED])
