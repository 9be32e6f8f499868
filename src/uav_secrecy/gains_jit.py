"""The scalar primitives of :mod:`uav_secrecy.gains`, compiled for the numba kernels.

The functions are *defined* once, in :mod:`uav_secrecy.gains` (as plain Python, so that NumPy-only users
such as the quasi-stationary solver never load numba); this module compiles those same functions with
``njit(inline="always")`` for ``trajectory.fast_kernels``, ``trajectory.fast_ipm`` and ``bounds.rewards``,
which inline them into their loops.

Example
-------
>>> float(gain_from_sq(1e11, 1e4, 1.0)), float(sq_distance_offset(3.0, 4.0, 0.0, -1.0))
(10000000.0, 16.0)
"""

from __future__ import annotations

from numba import njit

from . import gains as _gains

__all__ = ["gain_from_sq", "offset_factor", "path_loss", "path_loss_grad_scale", "rect_sq_distance_range",
           "smoothed_receiver_sq", "sq_distance", "sq_distance_offset"]


def _compile(fn):
    return njit(cache=True, inline="always")(fn)


sq_distance = _compile(_gains.sq_distance)
sq_distance_offset = _compile(_gains.sq_distance_offset)
offset_factor = _compile(_gains.offset_factor)
smoothed_receiver_sq = _compile(_gains.smoothed_receiver_sq)
gain_from_sq = _compile(_gains.gain_from_sq)
path_loss = _compile(_gains.path_loss)
path_loss_grad_scale = _compile(_gains.path_loss_grad_scale)
rect_sq_distance_range = _compile(_gains.rect_sq_distance_range)
