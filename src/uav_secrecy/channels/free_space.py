"""Free-space line-of-sight channel, the paper's eqs. (1)-(2): ``g = rho / d^alpha``.

With ``D = s + z^2 = h^2 + z^2`` the squared UAV-node distance and ``beta = alpha / 2``:

* gain ``g = rho D^-beta``; path loss ``l = rho / g = D^beta`` (the paper's zeta_k, eta_j);
* ``grad l = 2 beta D^(beta-1) (dx, dy, z)``, so ``A = 2 beta D^(beta-1)``; ``Hess l = A I_3 + B u u^T`` with
  ``u = (dx, dy, z)`` and ``B = 4 beta (beta - 1) D^(beta-2)``: ``l_z = A z``, ``C = B z``, ``l_zz = A + B z^2``;
* ``l`` is convex in the position for ``alpha >= 1`` (``A > 0``, ``B >= 0`` for ``beta >= 1``), so the
  tangent planes of eq. (34) are global lower bounds and eq. (33)'s constraint is convex;
* ``grad log g = -alpha (dx, dy, z) / D``, ``|grad log g|^2 = alpha^2 / D``; ``Hess log g = -alpha (I / D -
  2 u u^T / D^2)`` has the eigenvalues ``+alpha / D`` (along ``u``) and ``-alpha / D`` (twice): over a box
  every curvature bound is ``alpha / D_min`` with ``D_min = s_near + z_lo^2``;
* ``g`` decreases in ``s`` and in ``z``: over a box it lies in ``[g(s_far, z_hi), g(s_near, z_lo)]``.

Example
-------
>>> m = FreeSpace(alpha=2.0, rho=1e11)                # the preset: 80 dB at 1 m and 1 W
>>> float(m.gain_sz(0.0, 100.0)), float(gain(m.law(), 0.0, 100.0))
(10000000.0, 10000000.0)
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from typing import Any

import numpy as np

from .base import ChannelModel

__all__ = ["FreeSpace", "box_bounds", "box_gain_range", "box_log_curvature", "gain", "log_gain_grad",
           "path_loss_terms"]


# --------------------------------------------------------------------------- #
# primitives: law = [code, rho, alpha]; scalars or arrays (compiled by ``channels.compiled``)
# --------------------------------------------------------------------------- #
def gain(law, s, z):
    """``rho (s + z^2)^(-alpha/2)``."""
    half = 0.5 * law[2]
    d2 = s + z * z
    if half == 1.0:
        return law[1] / d2
    return law[1] * np.exp(-half * np.log(d2))


def path_loss_terms(law, s, z):
    """``(l, A, B, l_z, C, l_zz)`` of ``l = D^beta`` (module docstring)."""
    half = 0.5 * law[2]
    d2 = s + z * z
    if half == 1.0:
        return d2, 2.0 + 0.0 * d2, 0.0 * d2, 2.0 * z, 0.0 * d2, 2.0 + 0.0 * d2
    db1 = d2 ** (half - 1.0)
    a = 2.0 * half * db1
    b = 4.0 * half * (half - 1.0) * db1 / d2
    return db1 * d2, a, b, a * z, b * z, a + b * z * z


def log_gain_grad(law, s, z):
    """``(g, a, c)``: ``grad log g = (a dx, a dy, c)`` with ``a = -alpha / D``, ``c = a z``."""
    d2 = s + z * z
    a = -law[2] / d2
    return gain(law, s, z), a, a * z


def box_gain_range(law, s_near, s_far, z_lo, z_hi):
    """``(g(s_far, z_hi), g(s_near, z_lo))``: the gain decreases in both."""
    return gain(law, s_far, z_hi), gain(law, s_near, z_lo)


def box_log_curvature(law, s_near, s_far, z_lo, z_hi):
    """``(alpha / D_min,) * 3 + (alpha^2 / D_min,)`` with ``D_min = s_near + z_lo^2``."""
    k = law[2] / (s_near + z_lo * z_lo)
    return k, k, k, law[2] * k


def box_bounds(law, s_near, s_far, z_lo, z_hi):
    """:func:`box_gain_range` and :func:`box_log_curvature` in one: ``(lo, hi, up, down, norm, grad2)``."""
    lo, hi = box_gain_range(law, s_near, s_far, z_lo, z_hi)
    up, down, norm, grad2 = box_log_curvature(law, s_near, s_far, z_lo, z_hi)
    return lo, hi, up, down, norm, grad2


# --------------------------------------------------------------------------- #
# the model
# --------------------------------------------------------------------------- #
@dataclass(frozen=True, repr=False)
class FreeSpace(ChannelModel):
    """Free-space LoS gain of eqs. (1)-(2): ``g = rho / d^alpha``.

    Parameters
    ----------
    alpha : path-loss exponent (2..4).
    rho : gain per watt at unit distance (``beta_0 / sigma^2`` in 1/W, per the length unit used).
    """

    alpha: float
    rho: float

    name = "free-space"
    smooth_at_axis = True

    def parameters(self) -> tuple[float, ...]:
        return ()

    def rescaled(self, length_unit_m: float) -> "FreeSpace":
        return FreeSpace(self.alpha, self.rho / float(length_unit_m) ** self.alpha)

    def describe(self) -> dict[str, Any]:
        return {"channel_model": self.name, "path_loss_exponent": float(self.alpha)}

    def log_gain_lipschitz(self, z_min: float) -> float:
        """``alpha h / (h^2 + z^2) <= alpha / (2 z)``."""
        return self.alpha / (2.0 * z_min)

    def max_horizontal_gradient_box(self, s_near, s_far, z_lo, z_hi, power=1.0):
        """Exact maximum of ``|grad_q g| = alpha P rho h / (h^2 + z^2)^(alpha/2 + 1)`` over the box: at
        ``z = z_lo`` and ``h = clip(z_lo / sqrt(alpha + 1), h_near, h_far)`` (it rises, then falls in ``h``)."""
        peak = z_lo / math.sqrt(self.alpha + 1.0)
        h = np.clip(peak, np.sqrt(s_near), np.sqrt(s_far))
        return self.max_horizontal_gradient(h, z_lo, power)

    def reach(self, gain: float, z_lo: float, z_hi: float) -> float:
        """``sqrt((rho / gain)^(2/alpha) - z_lo^2)`` (0 when even the point over the node is weaker)."""
        h2 = (self.rho / gain) ** (1.0 / self.half) - z_lo * z_lo
        return math.sqrt(max(h2, 0.0))

    def dcp_path_loss(self, distance: Any) -> Any:
        import cvxpy as cp

        # exact power cone (approx=False): a rational approximation would break the SCA's lower bound
        return cp.square(distance) if self.alpha == 2.0 else cp.power(distance, self.alpha, approx=False)

    # -- the law's own closed forms (used by tests and the documentation) ------ #
    def squared_distance(self, positions: np.ndarray, nodes: np.ndarray,
                         offsets: np.ndarray | None = None) -> np.ndarray:
        """``(..., M)`` squared distances ``s + z^2`` of positions ``(..., 3)`` to nodes ``(M, 2)``."""
        positions = np.asarray(positions, dtype=float)
        return self.horizontal_sq(positions, nodes, offsets) + positions[..., None, 2] ** 2

    def gain_from_squared_distance(self, d2: np.ndarray, power: float = 1.0) -> np.ndarray:
        """``power * rho * d2^(-alpha/2)`` elementwise."""
        c = self.half
        prho = power * self.rho
        if c == 1.0:
            return prho / d2
        if c == 2.0:
            return prho / (d2 * d2)
        return prho * np.power(d2, -c)

    def path_loss(self, d2: np.ndarray) -> np.ndarray:
        """``d2^(alpha/2) = d^alpha`` elementwise."""
        return d2 ** self.half

    def path_loss_grad_scale(self, d2: np.ndarray) -> np.ndarray:
        """``grad d^alpha = path_loss_grad_scale(d2) * (x - w_x, y - w_y, z)``, i.e. ``alpha d2^(alpha/2 - 1)``."""
        return self.alpha * d2 ** (self.half - 1.0)

    def max_horizontal_gradient(self, h: np.ndarray, z: float, power: float = 1.0) -> np.ndarray:
        """``|grad_q g|`` at horizontal distance ``h`` and altitude ``z``: ``alpha P rho h / D^(alpha/2 + 1)``."""
        return self.alpha * power * self.rho * h * (h * h + z * z) ** (-self.half - 1.0)


FreeSpace.primitives = sys.modules[__name__]
MODEL = FreeSpace
