"""The per-node gain model, written once: the LoS channel of eqs. (1)-(2) and what the solvers need of it.

A UAV at ``(q, z)`` and a ground node at ``w`` have the channel power-to-noise ratio per watt

    g(q, z) = rho / s^(alpha/2),        s = ||q - w||^2 + z^2  (the squared distance),

with ``rho = beta_0 / sigma^2`` (``ChannelConfig.snr_per_watt_at_1m``, or ``TrajectoryProblem.rho`` in the
trajectory solvers' length unit). Every solver reads the channel through this module:

=====================================  ==========================================================
need                                   primitive (numba-compiled scalar; NumPy in ``LoSGainModel``)
=====================================  ==========================================================
squared distance ``s``                 :func:`sq_distance` / :meth:`LoSGainModel.squared_distance`
gain ``rho s^(-alpha/2)``              :func:`gain_from_sq` / :meth:`LoSGainModel.gain`
path loss ``s^(alpha/2) = d^alpha``    :func:`path_loss` (the paper's zeta_k, eta_j; eqs. (33)-(34))
gradient of ``d^alpha`` in (x, y, z)   :func:`path_loss_grad_scale` times ``(x - w_x, y - w_y, z)``
range of ``s`` over a box              :func:`rect_sq_distance_range` (nearest, farthest) horizontal
range of ``g`` over a box              :meth:`LoSGainModel.box_gain_range` (certificate, 2D search)
=====================================  ==========================================================

``channel`` (rates), ``static`` (altitude kernel, 2D search bounds), ``trajectory`` (the fast and the
reference SCA back ends) and ``bounds`` (box rewards) call these. A different gain model is one new set
of these primitives plus its tests; ``docs/architecture.md`` has the checklist.

Example
-------
>>> import numpy as np
>>> m = LoSGainModel(alpha=2.0, rho=1e11)           # the preset: 80 dB at 1 m and 1 W
>>> float(m.gain(np.array([0.0, 0.0, 100.0]), np.array([[0.0, 0.0]]))[0])
10000000.0
>>> float(gain_from_sq(1e11, 1e4, 1.0)), float(path_loss(1e4, 1.0))
(10000000.0, 10000.0)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["RECEIVER_SMOOTHING", "LoSGainModel", "effective_horizontal_sq", "gain_from_sq", "offset_factor",
           "smoothed_receiver_sq", "path_loss", "path_loss_grad_scale",
           "rect_sq_distance_range", "sq_distance", "sq_distance_offset", "squared_distances"]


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


def smoothed_receiver_sq(dx, dy, z, offset):
    """``(s, t, gx, gy)`` of the smoothed worst-case receiver distance ``s = (hh + r)^2 + z^2`` with
    ``hh = sqrt(h^2 + eps^2)`` (``eps`` = :data:`RECEIVER_SMOOTHING`), ``t = (hh + r) / hh`` and
    ``(gx, gy) = (dx, dy) / hh``: ``grad s = 2 (t dx, t dy, z)`` and the horizontal Hessian of ``s`` is
    ``2 (t I + (1 - t) g g^T)``. ``s`` is convex in the position and at least the exact worst case."""
    hh = math.sqrt(dx * dx + dy * dy + RECEIVER_SMOOTHING * RECEIVER_SMOOTHING)
    he = hh + offset
    return he * he + z * z, he / hh, dx / hh, dy / hh


def gain_from_sq(rho, s, half):
    """Gain per watt ``rho s^(-half)``, ``half = alpha / 2`` (eqs. (1)-(2) over sigma^2)."""
    if half == 1.0:
        return rho / s
    return rho * math.exp(-half * math.log(s))


def path_loss(s, half):
    """``s^half = d^alpha``: the paper's zeta_k / eta_j (the reciprocal gain up to rho)."""
    if half == 1.0:
        return s
    return s ** half


def path_loss_grad_scale(s, half):
    """``grad_(x, y, z) d^alpha = path_loss_grad_scale(s, half) * (x - w_x, y - w_y, z)`` (``= alpha s^(half-1)``)."""
    if half == 1.0:
        return 2.0
    return 2.0 * half * s ** (half - 1.0)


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


@dataclass(frozen=True)
class LoSGainModel:
    """The LoS gain model of eqs. (1)-(2): ``g = rho / s^(alpha/2)``.

    Parameters
    ----------
    alpha : path-loss exponent (2..4).
    rho : gain per watt at unit distance (``beta_0 / sigma^2`` in 1/W, per the length unit used).
    """

    alpha: float
    rho: float

    @property
    def half(self) -> float:
        return 0.5 * self.alpha

    def squared_distance(self, positions: np.ndarray, nodes: np.ndarray,
                         offsets: np.ndarray | None = None) -> np.ndarray:
        """``(..., M)`` squared distances of positions ``(..., 3)`` to nodes ``(M, 2)`` (effective with ``offsets``)."""
        return squared_distances(positions, nodes, offsets)

    def gain_from_squared_distance(self, s: np.ndarray, power: float = 1.0) -> np.ndarray:
        """``power * rho * s^(-alpha/2)`` elementwise (an SNR when ``power`` is the transmit power in W)."""
        c = self.half
        prho = power * self.rho
        if c == 1.0:
            return prho / s
        if c == 2.0:
            return prho / (s * s)
        return prho * np.power(s, -c)

    def path_loss(self, s: np.ndarray) -> np.ndarray:
        """``s^(alpha/2) = d^alpha`` elementwise (the paper's zeta_k / eta_j, convex in the position)."""
        return s ** self.half

    def path_loss_grad_scale(self, s: np.ndarray) -> np.ndarray:
        """``grad d^alpha = path_loss_grad_scale(s) * (x - w_x, y - w_y, z)``, i.e. ``alpha s^(alpha/2 - 1)``."""
        return self.alpha * s ** (self.half - 1.0)

    def gain(self, positions: np.ndarray, nodes: np.ndarray, offsets: np.ndarray | None = None) -> np.ndarray:
        """Gain per watt ``(..., M)`` for positions ``(..., 3)`` and nodes ``(M, 2)``, eqs. (1)-(2) / sigma^2.

        With ``offsets`` (one per node): the gain at the point ``max(h + offset, 0)`` away horizontally, i.e. the
        smallest (``+r``) or the largest (``-r``) gain over a node's uncertainty disk of radius ``r``."""
        return self.rho * self.squared_distance(positions, nodes, offsets) ** (-self.half)

    def box_gain_range(self, near2: np.ndarray, far2: np.ndarray, z_lo: float, z_hi: float,
                       power: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """(smallest, largest) gain over boxes whose squared horizontal distances to a node lie in
        ``[near2, far2]`` and whose altitudes lie in ``[z_lo, z_hi]`` (the gain decreases in ``s``)."""
        return (self.gain_from_squared_distance(far2 + z_hi * z_hi, power),
                self.gain_from_squared_distance(near2 + z_lo * z_lo, power))

    def max_horizontal_gradient(self, d: np.ndarray, z: float, power: float = 1.0) -> np.ndarray:
        """``|grad_q g|`` at horizontal distance ``d`` and altitude ``z``: ``alpha P rho d / s^(alpha/2 + 1)``."""
        return self.alpha * power * self.rho * d * (d * d + z * z) ** (-self.half - 1.0)
