"""The geometry between the UAV and the ground nodes, written once: distances, uncertainty offsets, boxes.

Every gain law (:mod:`uav_secrecy.channels`) is a function of the horizontal distance ``h`` (or its square
``s``) and the altitude ``z``; this module computes those from positions, for exactly known nodes and for
nodes known to lie in a disk (the worst case over the disk moves ``h`` by ``+r`` for a receiver and ``-r``
for an eavesdropper, because every law is non-increasing in ``h``):

=========================================  ===================================================
need                                       function (plain scalars, compiled by ``gains_jit``)
=========================================  ===================================================
squared distance ``s + z^2``               :func:`sq_distance`, :func:`squared_distances` (NumPy)
effective (worst-case) distance            :func:`sq_distance_offset`, :func:`effective_horizontal_sq`
gradient factor of the effective one       :func:`offset_factor`
smoothed receiver distance (SCA)           :func:`smoothed_receiver_s`
range of ``s`` over a rectangle            :func:`rect_sq_distance_range`
=========================================  ===================================================

``LoSGainModel`` is the paper's free-space law, :class:`uav_secrecy.channels.free_space.FreeSpace`.

Example
-------
>>> import numpy as np
>>> float(sq_distance(3.0, 4.0, 12.0)), rect_sq_distance_range(0.0, 0.0, 1.0, 1.0, 3.0, 0.0)
(169.0, (4.0, 17.0))
>>> float(LoSGainModel(alpha=2.0, rho=1e11).gain(np.array([0.0, 0.0, 100.0]), np.array([[0.0, 0.0]]))[0])
10000000.0
"""

from __future__ import annotations

import math

import numpy as np

from .channels.free_space import FreeSpace as LoSGainModel

__all__ = ["RECEIVER_SMOOTHING", "LoSGainModel", "effective_horizontal_sq", "offset_factor",
           "smoothed_receiver_s", "rect_sq_distance_range", "sq_distance", "sq_distance_offset", "squared_distances"]


# --------------------------------------------------------------------------- #
# scalar primitives: plain Python here (so that NumPy-only users such as ``static`` never load numba);
# :mod:`uav_secrecy.gains_jit` compiles these very functions for the numba kernels (inlined)
# --------------------------------------------------------------------------- #
def sq_distance(dx, dy, z):
    """Squared UAV-node distance ``s = dx^2 + dy^2 + z^2`` (m^2 or length units^2)."""
    return dx * dx + dy * dy + z * z


def sq_distance_offset(dx, dy, z, offset):
    """Effective squared distance with the horizontal distance moved by ``offset``: ``max(h + offset, 0)^2 + z^2``
    (``h = sqrt(dx^2 + dy^2)``). ``offset = +r``: the farthest point of a node's uncertainty disk of radius
    ``r`` (worst case for a receiver); ``-r``: the nearest (worst case for an eavesdropper); 0: the node itself."""
    if offset == 0.0:
        return dx * dx + dy * dy + z * z
    h = math.sqrt(dx * dx + dy * dy) + offset
    if h < 0.0:
        h = 0.0
    return h * h + z * z


def offset_factor(dx, dy, offset):
    """``h_eff / h`` with ``h_eff = max(h + offset, 0)``: the gradient of :func:`sq_distance_offset` in the
    horizontal position is ``2 offset_factor * (dx, dy)`` (1 without an offset; 0 where the UAV is over an
    eavesdropper's disk, ``h <= -offset``, where the worst-case distance is the altitude alone)."""
    if offset == 0.0:
        return 1.0
    h = math.sqrt(dx * dx + dy * dy)
    he = h + offset
    if he <= 0.0 or h <= 0.0:
        return 0.0
    return he / h


#: smoothing length (solver units) of a receiver's worst-case distance ``h + r`` inside the SCA surrogate:
#: ``sqrt(h^2 + eps^2) + r >= h + r`` keeps the surrogate a global lower bound and twice differentiable
RECEIVER_SMOOTHING = 1e-4


def smoothed_receiver_s(dx, dy, offset):
    """``(s, t, gx, gy)`` of the smoothed worst-case receiver distance, horizontally: ``s = (hh + r)^2`` with
    ``hh = sqrt(h^2 + eps^2)`` (``eps`` = :data:`RECEIVER_SMOOTHING`), ``t = (hh + r) / hh`` and
    ``(gx, gy) = (dx, dy) / hh``: ``grad s = 2 t (dx, dy)`` and ``Hess s = 2 (t I + (1 - t) g g^T)``. ``s`` is
    convex in the position and at least the exact worst case (every gain law is non-increasing in ``s``)."""
    hh = math.sqrt(dx * dx + dy * dy + RECEIVER_SMOOTHING * RECEIVER_SMOOTHING)
    he = hh + offset
    return he * he, he / hh, dx / hh, dy / hh

def rect_sq_distance_range(cx, cy, hx, hy, wx, wy):
    """(nearest, farthest) squared *horizontal* distance from the rectangle of centre (cx, cy) and half-widths
    (hx, hy) to the node (wx, wy). With the altitude interval [z_lo, z_hi] the squared distance ``s`` of any
    point of the box lies in ``[near + z_lo^2, far + z_hi^2]``."""
    dx = abs(cx - wx)
    dy = abs(cy - wy)
    nx = dx - hx
    ny = dy - hy
    if nx < 0.0:
        nx = 0.0
    if ny < 0.0:
        ny = 0.0
    fx = dx + hx
    fy = dy + hy
    return nx * nx + ny * ny, fx * fx + fy * fy


# --------------------------------------------------------------------------- #
# NumPy model (vectorised over positions and nodes)
# --------------------------------------------------------------------------- #
def squared_distances(positions: np.ndarray, nodes: np.ndarray, offsets: np.ndarray | None = None) -> np.ndarray:
    """``||q - w||^2 + z^2`` for every position and node, or with ``offsets`` (one per node, same unit) the
    effective ``max(||q - w|| + offset, 0)^2 + z^2`` of :func:`sq_distance_offset`.

    Input: positions ``(..., 3)``, nodes ``(M, 2)`` (same length unit). Output: ``(..., M)``.
    """
    positions = np.asarray(positions, dtype=float)
    nodes = np.asarray(nodes, dtype=float).reshape(-1, 2)
    dx = positions[..., None, 0] - nodes[:, 0]
    dy = positions[..., None, 1] - nodes[:, 1]
    h2 = dx * dx + dy * dy
    if offsets is not None and np.any(offsets):
        h2 = effective_horizontal_sq(h2, offsets)
    return h2 + positions[..., None, 2] ** 2


def effective_horizontal_sq(h2: np.ndarray, offsets: np.ndarray | None) -> np.ndarray:
    """``max(sqrt(h2) + offset, 0)^2`` per node (last axis), the worst-case squared horizontal distance over
    uncertainty disks (``offset = +r`` receivers, ``-r`` eavesdroppers); ``h2`` unchanged without offsets."""
    if offsets is None or not np.any(offsets):
        return h2
    h = np.maximum(np.sqrt(h2) + np.asarray(offsets, dtype=float), 0.0)
    return h * h
