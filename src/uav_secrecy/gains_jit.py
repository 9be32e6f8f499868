"""The scalar geometry of :mod:`uav_secrecy.gains`, compiled for the numba kernels (the gain laws' own
primitives are compiled by :mod:`uav_secrecy.channels.compiled`).

The functions are *defined* once, in :mod:`uav_secrecy.gains` (as plain Python, so that NumPy-only users
such as the quasi-stationary solver never load numba); this module compiles those same functions with
``njit(inline="always")`` for ``trajectory.fast_kernels``, ``trajectory.fast_ipm`` and ``bounds.rewards``,
which inline them into their loops.

Example
-------
>>> float(sq_distance(3.0, 4.0, 12.0)), float(sq_distance_offset(3.0, 4.0, 0.0, -1.0))
(169.0, 16.0)
"""

from __future__ import annotations

from numba import njit

from . import gains as _gains

__all__ = ["offset_factor", "rect_sq_distance_range", "smoothed_receiver_s", "sq_distance", "sq_distance_offset"]


def _compile(fn):
    return njit(cache=True, inline="always")(fn)


sq_distance = _compile(_gains.sq_distance)
sq_distance_offset = _compile(_gains.sq_distance_offset)
offset_factor = _compile(_gains.offset_factor)
smoothed_receiver_s = _compile(_gains.smoothed_receiver_s)
rect_sq_distance_range = _compile(_gains.rect_sq_distance_range)
