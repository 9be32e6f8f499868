"""The channel-model abstraction: what every solver needs of a gain law, written once per law.

A channel model is the average power gain (per watt, over the noise power) between a UAV at altitude ``z``
and a ground node at horizontal distance ``h``, a function ``g(h, z)`` of these two numbers only (every
ground node is at ground level). Every solver reads it through :class:`ChannelModel`:

=========================================  ==============================================================
need                                       primitive (``law`` record, ``s = h^2``; see below)
=========================================  ==============================================================
gain ``g``                                 ``gain(law, s, z)``
path loss ``l = rho / g`` with its         ``path_loss_terms(law, s, z) -> (l, A, B, l_z, C, l_zz)``:
gradient and Hessian in the position       ``grad l = (A dx, A dy, l_z)``, ``Hess = [[A I + B v v^T, C v],
                                           [C v^T, l_zz]]`` with ``v = (dx, dy)`` (SCA, eqs. (33)-(34))
``g`` and ``grad log g``                   ``log_gain_grad(law, s, z) -> (g, a, c)``: ``grad log g = (a dx,
                                           a dy, c)`` (the certificate's centre values)
range of ``g`` over a box                  ``box_gain_range(law, s_near, s_far, z_lo, z_hi) -> (lo, hi)``
curvature of ``log g`` over a box          ``box_log_curvature(law, s_near, s_far, z_lo, z_hi) ->
                                           (up, down, norm, grad2)``: bounds of the largest eigenvalue of
                                           ``Hess log g`` and of ``-Hess log g``, of its spectral norm and of
                                           ``|grad log g|^2`` (the certificate's second-order bounds)
both over a box                            ``box_bounds(law, ...) -> (lo, hi, up, down, norm, grad2)``
=========================================  ==============================================================

The primitives are plain functions of the model's module (NumPy operations that work on scalars and arrays
alike, branching only on parameters), compiled for the kernels by :mod:`uav_secrecy.channels.compiled`; the
model's ``law`` record ``[code, rho, alpha, ...]`` (float64) carries its parameters into them. The squared
horizontal distance ``s`` is the *effective* one with location uncertainty (``max(h +- r, 0)^2``): every
model must be non-increasing in ``h`` at every altitude, so that the worst case over a node's uncertainty
disk is its farthest point for a receiver and its nearest for an eavesdropper (and the strongest
non-colluding eavesdropper at a given altitude is the horizontally nearest one).

Capabilities a solver checks instead of assuming a law (it names what is missing in one line):

* ``smooth_at_axis``: the path loss is twice differentiable in the position over a node (a function of
  ``s = h^2``). Otherwise the SCA evaluates the receivers' path loss at ``s + eps^2`` (an upper bound of it,
  since it increases in ``s``; ``eps`` = :data:`uav_secrecy.gains.RECEIVER_SMOOTHING`).
* :meth:`ChannelModel.path_loss_negative_curvature`: 0 when the path loss is convex in the position over the
  mission's region (the paper's SCA surrogates are then global lower bounds; eqs. (33)-(34)).
* :meth:`ChannelModel.dcp_path_loss`: a CVXPY expression of the path loss, for the reference back end.

Adding a model: ``docs/architecture.md`` ("Adding a channel model").
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Any, ClassVar, Mapping

import numpy as np

__all__ = ["ChannelModel"]


class ChannelModel(ABC):
    """A radial air-to-ground gain law ``g(h, z)`` (per watt over the noise power).

    Subclasses set :attr:`name`, implement :meth:`parameters` (the ``law`` record after ``code, rho,
    alpha``), :meth:`rescaled`, :meth:`describe` and bind the module's primitives (:attr:`primitives`).

    Attributes
    ----------
    alpha : path-loss exponent.
    rho : gain per watt at unit distance (in the model's length unit), ``beta_0 / sigma^2``.
    """

    #: the model's name in scenario files and results (``[channel] model = ...``)
    name: ClassVar[str] = ""
    #: the path loss is a smooth function of ``s = h^2`` (no kink over a node)
    smooth_at_axis: ClassVar[bool] = True
    #: the module holding the primitives (``gain``, ``path_loss_terms``, ...); set by each model
    primitives: ClassVar[Any] = None
    #: the model's own ``[channel]`` keys in scenario files: key -> what to write (errors and ``show`` use it)
    config_keys: ClassVar[dict[str, str]] = {}
    #: the model's own keys that take one of a few names, with their choices and default (first): what an
    #: interface offers as a menu (the explorer's environment selector)
    config_choices: ClassVar[dict[str, tuple[str, ...]]] = {}
    #: the model's code in the compiled kernels' dispatch, set by the registry (:mod:`uav_secrecy.channels`)
    code: ClassVar[int] = -1

    alpha: float
    rho: float

    # -- identity ------------------------------------------------------------ #
    @abstractmethod
    def parameters(self) -> tuple[float, ...]:
        """The model's own parameters, in the order of its ``law`` record after ``(code, rho, alpha)``."""

    @abstractmethod
    def rescaled(self, length_unit_m: float) -> "ChannelModel":
        """The same law with lengths measured in ``length_unit_m`` metres (``rho`` rescaled)."""

    @abstractmethod
    def describe(self) -> dict[str, Any]:
        """JSON-ready description: ``{"channel_model": name, ...parameters}`` (what results and ``show`` print)."""

    @classmethod
    def from_config(cls, alpha: float, rho: float, options: Mapping[str, Any]) -> "ChannelModel":
        """The model in metres from the scenario's validated ``alpha``, ``rho`` (``snr_per_watt_at_1m``) and the
        model's own keys ``options`` (a subset of :attr:`config_keys`); raises
        :class:`~uav_secrecy.validation.ScenarioError` naming ``channel.<key>`` for a bad value."""
        return cls(alpha, rho)

    def config(self) -> dict[str, Any]:
        """The model's own ``[channel]`` keys that rebuild it with :meth:`from_config` (scenario files)."""
        return {}

    def law(self) -> np.ndarray:
        """The kernels' record ``[code, rho, alpha, *parameters()]`` (float64, C-contiguous; built once per
        model, not to be modified)."""
        law = self.__dict__.get("_law")
        if law is None:
            law = np.ascontiguousarray([float(type(self).code), float(self.rho), float(self.alpha),
                                        *map(float, self.parameters())], dtype=np.float64)
            self.__dict__["_law"] = law   # frozen dataclasses: cached outside the fields
        return law

    @property
    def half(self) -> float:
        """``alpha / 2``."""
        return 0.5 * self.alpha

    # -- NumPy API (vectorised) ---------------------------------------------- #
    def gain_sz(self, s: np.ndarray, z: np.ndarray, power: float = 1.0) -> np.ndarray:
        """``power * g`` at squared horizontal distance ``s`` and altitude ``z`` (broadcast)."""
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            g = self.primitives.gain(self.law(), np.asarray(s, dtype=float), np.asarray(z, dtype=float))
        return g * power if power != 1.0 else g

    def gain_and_dz(self, s: np.ndarray, z: np.ndarray, power: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """``(power g, power dg/dz)`` at ``(s, z)`` (the quasi-stationary altitude search)."""
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            g, _, c = self.primitives.log_gain_grad(self.law(), np.asarray(s, dtype=float),
                                                    np.asarray(z, dtype=float))
        g = g * power
        return g, g * c

    @staticmethod
    def horizontal_sq(positions: np.ndarray, nodes: np.ndarray, offsets: np.ndarray | None = None) -> np.ndarray:
        """``(..., M)`` squared horizontal distances of positions ``(..., 3)`` to nodes ``(M, 2)``, the
        effective ``max(h + offset, 0)^2`` with ``offsets`` (one per node)."""
        positions = np.asarray(positions, dtype=float)
        nodes = np.asarray(nodes, dtype=float).reshape(-1, 2)
        dx = positions[..., None, 0] - nodes[:, 0]
        dy = positions[..., None, 1] - nodes[:, 1]
        s = dx * dx + dy * dy
        if offsets is not None and np.any(offsets):
            h = np.maximum(np.sqrt(s) + np.asarray(offsets, dtype=float), 0.0)
            s = h * h
        return s

    def gain(self, positions: np.ndarray, nodes: np.ndarray, offsets: np.ndarray | None = None) -> np.ndarray:
        """Gain per watt ``(..., M)`` for UAV positions ``(..., 3)`` and nodes ``(M, 2)``.

        With ``offsets`` (one per node, ``+r`` receivers, ``-r`` eavesdroppers): the gain at the point
        ``max(h + offset, 0)`` away horizontally, i.e. the smallest (``+r``) or the largest (``-r``) gain over
        a node's uncertainty disk of radius ``r`` (the law is non-increasing in ``h``)."""
        positions = np.asarray(positions, dtype=float)
        return self.gain_sz(self.horizontal_sq(positions, nodes, offsets), positions[..., None, 2])

    def box_gain_range(self, s_near: np.ndarray, s_far: np.ndarray, z_lo: float, z_hi: float,
                       power: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """(smallest, largest) gain times ``power`` over boxes whose squared horizontal distances to a node
        lie in ``[s_near, s_far]`` and whose altitudes lie in ``[z_lo, z_hi]`` (a sound enclosure)."""
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            lo, hi = self.primitives.box_gain_range(self.law(), np.asarray(s_near, dtype=float),
                                                    np.asarray(s_far, dtype=float), np.asarray(z_lo, dtype=float),
                                                    np.asarray(z_hi, dtype=float))
        return lo * power, hi * power

    def box_log_curvature(self, s_near: float, s_far: float, z_lo: float, z_hi: float
                          ) -> tuple[float, float, float, float]:
        """``(up, down, norm, grad2)`` over a box (see the module docstring); scalars."""
        return tuple(float(v) for v in self.primitives.box_log_curvature(self.law(), float(s_near),
                                                                         float(s_far), float(z_lo), float(z_hi)))

    def path_loss_terms(self, s: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, ...]:
        """``(l, A, B, l_z, C, l_zz)`` of the path loss ``l = rho / g`` (see the module docstring)."""
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            return self.primitives.path_loss_terms(self.law(), np.asarray(s, dtype=float),
                                                   np.asarray(z, dtype=float))

    def log_gain_grad(self, s: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(g, a, c)`` with ``grad log g = (a dx, a dy, c)``."""
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            return self.primitives.log_gain_grad(self.law(), np.asarray(s, dtype=float),
                                                 np.asarray(z, dtype=float))

    # -- derived bounds (generic; a model may override with a tighter closed form) -------- #
    def max_horizontal_gradient_box(self, s_near: np.ndarray, s_far: np.ndarray, z_lo: float, z_hi: float,
                                    power: float = 1.0) -> np.ndarray:
        """A bound of ``|grad_q (power g)|`` over the boxes (certified 2D search): the largest gain times the
        largest ``|grad log g|`` (``sqrt(grad2)`` of :meth:`box_log_curvature`)."""
        s_near = np.asarray(s_near, dtype=float)
        s_far = np.broadcast_to(np.asarray(s_far, dtype=float), s_near.shape)
        _, hi = self.box_gain_range(s_near, s_far, z_lo, z_hi, power)
        grad = np.vectorize(lambda a, b: math.sqrt(self.box_log_curvature(a, b, z_lo, z_hi)[3]))(s_near, s_far)
        return hi * grad

    @abstractmethod
    def log_gain_lipschitz(self, z_min: float) -> float:
        """A bound of ``|grad_q log g|`` (horizontal gradient) over every position at altitude ``>= z_min``."""

    def reach(self, gain: float, z_lo: float, z_hi: float) -> float:
        """Largest horizontal distance at which the gain can still reach ``gain`` at some altitude of
        ``[z_lo, z_hi]`` (0 if not even over the node): beyond it the box bound of the gain is below ``gain``.
        Bisection on the non-increasing :meth:`box_gain_range` bound (a model may give a closed form)."""
        def top(h: float) -> float:
            return float(self.box_gain_range(np.float64(h * h), np.float64(h * h), z_lo, z_hi)[1])

        if top(0.0) < gain:
            return 0.0
        hi = max(1.0, z_hi)
        while top(hi) >= gain:
            hi *= 2.0
            if hi > 1e12:
                return math.inf
        from scipy.optimize import brentq

        return float(brentq(lambda h: top(h) - gain, 0.0, hi, xtol=1e-12 * hi, rtol=1e-12))

    def path_loss_negative_curvature(self, z_lo: float, z_hi: float, h_max: float) -> float:
        """A bound of ``max(0, -lambda_min(Hess l))`` of the path loss ``l = rho / g`` over the positions at
        altitudes in ``[z_lo, z_hi]`` within horizontal distance ``h_max`` of a node: 0 when ``l`` is convex
        there (the default: the model's docstring proves it, or the model overrides this)."""
        return 0.0

    def dcp_path_loss(self, distance: Any) -> Any | None:
        """The path loss ``l`` as a convex CVXPY expression of the (convex, non-negative) Euclidean distance
        expression ``distance``, non-decreasing in it, or None when ``l`` is not a function of the distance
        alone (the reference back end then declines the model)."""
        return None

    # -- misc ------------------------------------------------------------------- #
    def __repr__(self) -> str:
        params = ", ".join(f"{k}={v!r}" for k, v in self.describe().items() if k != "channel_model")
        return f"{type(self).__name__}({params})"
