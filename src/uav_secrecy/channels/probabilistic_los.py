"""Probabilistic line-of-sight channel (Al-Hourani, Kandeepan and Lardner, IEEE WCL 2014), averaged.

A UAV at altitude ``z`` sees a ground node at horizontal distance ``h`` under the elevation angle
``theta = atan(z / h)`` (``theta_deg = (180/pi) theta``), with line of sight with probability

    P_LoS(theta) = 1 / (1 + a exp(-b (theta_deg - a))),

and the average gain is the free-space gain times the average excess loss,

    g = rho d^-alpha F(theta),    F = P_LoS 10^(-eta_LoS/10) + (1 - P_LoS) 10^(-eta_NLoS/10).

Environments ``(a, b, eta_LoS dB, eta_NLoS dB)``: :data:`ENVIRONMENTS`.

Derivatives (``theta`` in radians, ``kappa = 180 / pi``, ``D = h^2 + z^2``, ``beta = alpha / 2``). With
``Delta = c_LoS - c_NLoS > 0`` (``c = 10^(-eta/10)``) and ``L = log F``:
``dP/dtheta = b kappa P (1 - P)``, ``L' = Delta b kappa P (1 - P) / F >= 0`` and
``L'' = Delta (b kappa)^2 P (1 - P)(1 - 2P) / F - L'^2``. With ``theta_h = -z / D``, ``theta_z = h / D``:

* ``grad log g = -((alpha + L' z / h) / D (dx, dy), (alpha z - L' h) / D)``, ``|grad log g|^2 = (alpha^2 +
  L'^2) / D``;
* path loss ``l = rho / g = D^beta / F``: ``A = l (alpha + L' z / h) / D``,
  ``B = l [4 beta (beta - 1) / D^2 + (4 beta - 2) L' z / (h D^2) + (L'^2 - L'') z^2 / (h^2 D^2) - L' z / (D h^3)]``,
  ``l_z = l (alpha z - L' h) / D``, ``C = l [4 beta (beta - 1) z + (L'' - L'^2) z + L' (2 beta - 1)(z^2 - h^2) / h]
  / D^2``, ``l_zz = l [2 beta h^2 + 2 beta (2 beta - 1) z^2 + (2 - 4 beta) L' h z + (L'^2 - L'') h^2] / D^2``
  (``tests/test_channels.py`` checks them against finite differences).

Properties the solvers rely on (each proved here, each tested):

* **Monotone in h.** Both factors of ``g`` decrease in ``h`` at a fixed altitude (``d`` grows, ``theta``
  falls, ``F`` increases in ``theta`` because ``c_LoS > c_NLoS``). So the worst case over a node's
  uncertainty disk is still its farthest point for a receiver and its nearest for an eavesdropper (the
  elevation term does not change this: the UAV's altitude is the same for every point of the disk), and
  the strongest non-colluding eavesdropper at an altitude is the horizontally nearest one.
* **Box range.** ``d^-alpha`` decreases in ``s`` and ``z``, ``F`` increases in ``theta``, which increases in
  ``z`` and decreases in ``s``: over a box, ``g <= rho D(s_near, z_lo)^-beta F(theta(s_near, z_hi))`` and
  ``g >= rho D(s_far, z_hi)^-beta F(theta(s_far, z_lo))``.
* **Curvature of log g over a box.** ``Hess log g = Hess(-beta log D) + L'' grad theta grad theta^T +
  L' Hess theta``; the first has the eigenvalues ``+alpha / D`` (radial) and ``-alpha / D``; ``|grad theta|^2 =
  1 / D``; ``theta`` is the polar angle in the vertical plane through the node (harmonic there, Hessian
  eigenvalues ``+-1 / D``) and its azimuthal curvature is ``-z / (h D) = -tan(theta) / D``. By Weyl's
  inequality ``lambda_max(Hess log g) <= (alpha + max(L'', 0) + L') / D`` and ``lambda_max(-Hess log g) <=
  (alpha + max(-L'', 0) + L' max(1, tan theta)) / D``; over a box ``L'`` and ``L''`` are bounded by interval
  arithmetic on ``P(1-P)`` and ``P(1-P)(1-2P)`` (monotone ``P``, a concave quadratic and a cubic in ``P``).
  ``-log g`` has a concave kink over the node (``theta`` is a cone there), so the second bound is infinite
  for a box above a node: the certificate then uses its interval bound there.
* **Path loss.** ``l = d^alpha H(theta)`` (``H = 1 / F``) is positively homogeneous of degree ``alpha``; its
  Hessian at distance ``d`` is ``d^(alpha-2)`` times that at ``d = 1``, whose eigenvalues are those of
  ``[[alpha (alpha-1) H, (alpha-1) H'], [(alpha-1) H', H'' + alpha H]]`` and the azimuthal ``alpha H - H' tan
  theta`` (``>= 0``: ``H' <= 0``). :meth:`ProbabilisticLoS.path_loss_negative_curvature` evaluates them on
  a fine grid of elevations: for ``alpha = 2`` all four environments are convex at every elevation in
  ``(0, 90]`` degrees (the paper's SCA surrogates stay global lower bounds); some larger exponents are
  not at low elevations (far from the node), and the solvers then say so.
* **Kink over a node.** ``l`` is not differentiable at ``h = 0`` (a convex cone point, ``theta`` a concave
  cone); ``smooth_at_axis`` is False, so the SCA evaluates receivers at ``s + eps^2`` (an upper bound of the
  path loss, convex, twice differentiable).

Example
-------
>>> m = ProbabilisticLoS.from_environment("urban", alpha=2.0, rho=1e11)
>>> round(float(m.gain_sz(0.0, 100.0)) / 1e7, 4)     # straight above: LoS, 1 dB excess loss
0.7943
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from ..validation import ScenarioError, check_choice, check_number
from .base import ChannelModel

__all__ = ["DEFAULT_ENVIRONMENT", "ENVIRONMENTS", "ProbabilisticLoS", "box_bounds", "box_gain_range",
           "box_log_curvature", "gain", "log_gain_grad", "los_probability", "path_loss_terms"]

#: ``environment -> (a, b, eta_LoS dB, eta_NLoS dB)`` (Al-Hourani et al. 2014, Table I at 2 GHz)
ENVIRONMENTS: dict[str, tuple[float, float, float, float]] = {
    "suburban": (4.88, 0.43, 0.1, 21.0),
    "urban": (9.61, 0.16, 1.0, 20.0),
    "dense-urban": (12.08, 0.11, 1.6, 23.0),
    "highrise-urban": (27.23, 0.08, 2.3, 34.0),
}
DEFAULT_ENVIRONMENT = "urban"

_DEG = 180.0 / math.pi
#: the primitives compiled inline (:mod:`uav_secrecy.channels.compiled`): none, they are long (transcendental
#: functions, interval logic) and out of line they keep the kernels' code small for every model
INLINE_PRIMITIVES = ()
_S_FLOOR = 1e-300   # the horizontal distance's square root is taken of s >= this (a kink point, h = 0)


# --------------------------------------------------------------------------- #
# primitives: law = [code, rho, alpha, a, b, c_LoS, c_NLoS] (c = 10^(-eta/10)); scalars or arrays
# --------------------------------------------------------------------------- #
def los_probability(law, theta):
    """``P_LoS`` at the elevation ``theta`` (radians)."""
    return 1.0 / (1.0 + law[3] * np.exp(-law[4] * (_DEG * theta - law[3])))


def _excess(law, theta):
    """``(F, L', L'')`` at the elevation ``theta`` (radians): the average excess gain and the derivatives of
    its logarithm per radian (module docstring)."""
    a = law[3]
    bk = law[4] * _DEG
    e = a * np.exp(-law[4] * (_DEG * theta - a))
    p = 1.0 / (1.0 + e)
    q = e * p * p                       # P (1 - P)
    delta = law[5] - law[6]
    f = law[6] + delta * p
    dq = delta * bk * q / f
    l1 = dq
    l2 = dq * bk * (1.0 - 2.0 * p) - l1 * l1
    return f, l1, l2


def _free_space(law, d2):
    half = 0.5 * law[2]
    if half == 1.0:
        return 1.0 / d2
    return np.exp(-half * np.log(d2))


def gain(law, s, z):
    """``rho D^-beta F(theta)``."""
    f = law[6] + (law[5] - law[6]) * los_probability(law, np.arctan2(z, np.sqrt(s)))
    return law[1] * _free_space(law, s + z * z) * f


def path_loss_terms(law, s, z):
    """``(l, A, B, l_z, C, l_zz)`` of ``l = D^beta / F`` (module docstring; infinite ``A, B, C`` at ``h = 0``)."""
    alpha = law[2]
    beta = 0.5 * alpha
    h = np.sqrt(np.maximum(s, _S_FLOOR))
    d2 = s + z * z
    f, l1, l2 = _excess(law, np.arctan2(z, h))
    pl = 1.0 / (_free_space(law, d2) * f)
    inv_h = 1.0 / h
    zh = z * inv_h
    u = pl / d2                         # l / D
    w = u / d2                          # l / D^2
    k = 4.0 * beta * (beta - 1.0)
    m = l1 * l1 - l2
    a = u * (alpha + l1 * zh)
    b = w * (k + (4.0 * beta - 2.0) * l1 * zh + m * zh * zh) - u * l1 * zh * inv_h * inv_h
    lz = u * (alpha * z - l1 * h)
    c = w * ((k - m) * z + l1 * (2.0 * beta - 1.0) * (z * zh - h))
    lzz = w * ((2.0 * beta + m) * s + 2.0 * beta * (2.0 * beta - 1.0) * z * z + (2.0 - 4.0 * beta) * l1 * h * z)
    return pl, a, b, lz, c, lzz


def log_gain_grad(law, s, z):
    """``(g, a, c)``: ``grad log g = (a dx, a dy, c)``; over a node (``h = 0``) ``a dx = a dy = 0``, a
    supergradient of the concave kink of ``log g`` there."""
    alpha = law[2]
    h = np.sqrt(np.maximum(s, _S_FLOOR))
    d2 = s + z * z
    f, l1, _ = _excess(law, np.arctan2(z, h))
    inv_d2 = 1.0 / d2
    return (law[1] * _free_space(law, d2) * f, -(alpha + l1 * z / h) * inv_d2, -(alpha * z - l1 * h) * inv_d2)


def box_gain_range(law, s_near, s_far, z_lo, z_hi):
    """``(lo, hi)``: each factor of ``g`` at its own extreme corner of the box (module docstring)."""
    f_hi = law[6] + (law[5] - law[6]) * los_probability(law, np.arctan2(z_hi, np.sqrt(s_near)))
    f_lo = law[6] + (law[5] - law[6]) * los_probability(law, np.arctan2(z_lo, np.sqrt(s_far)))
    return (law[1] * _free_space(law, s_far + z_hi * z_hi) * f_lo,
            law[1] * _free_space(law, s_near + z_lo * z_lo) * f_hi)


def _quad_range(p_lo, p_hi):
    """Range of ``p (1 - p)`` over ``[p_lo, p_hi]`` (concave, largest at 1/2)."""
    v_lo = p_lo * (1.0 - p_lo)
    v_hi = p_hi * (1.0 - p_hi)
    top = 0.25 if (p_lo <= 0.5) and (0.5 <= p_hi) else max(v_lo, v_hi)
    return min(v_lo, v_hi), top


def _cubic_range(p_lo, p_hi):
    """Range of ``p (1 - p)(1 - 2p)`` over ``[p_lo, p_hi]`` (stationary at ``(3 +- sqrt 3) / 6``)."""
    lo = p_lo * (1.0 - p_lo) * (1.0 - 2.0 * p_lo)
    hi = lo
    v = p_hi * (1.0 - p_hi) * (1.0 - 2.0 * p_hi)
    lo = min(lo, v)
    hi = max(hi, v)
    for r in (0.21132486540518713, 0.7886751345948129):
        if p_lo < r < p_hi:
            v = r * (1.0 - r) * (1.0 - 2.0 * r)
            lo = min(lo, v)
            hi = max(hi, v)
    return lo, hi


def box_log_curvature(law, s_near, s_far, z_lo, z_hi):
    """``(up, down, norm, grad2)`` over the box (module docstring); ``down`` (and ``norm``) infinite when the
    box reaches over the node (``s_near = 0``). Scalars."""
    return box_bounds(law, s_near, s_far, z_lo, z_hi)[2:]


def box_bounds(law, s_near, s_far, z_lo, z_hi):
    """:func:`box_gain_range` and :func:`box_log_curvature` in one (the elevation range and the LoS
    probabilities at its ends computed once): ``(lo, hi, up, down, norm, grad2)``. Scalars."""
    alpha = law[2]
    bk = law[4] * _DEG
    delta = law[5] - law[6]
    h_near = math.sqrt(s_near)
    p_hi = los_probability(law, math.atan2(z_hi, h_near))
    p_lo = los_probability(law, math.atan2(z_lo, math.sqrt(s_far)))
    f_lo = law[6] + delta * p_lo
    f_hi = law[6] + delta * p_hi
    inv_lo = 1.0 / f_lo
    inv_hi = 1.0 / f_hi
    d2 = s_near + z_lo * z_lo
    g_lo = law[1] * _free_space(law, s_far + z_hi * z_hi) * f_lo
    g_hi = law[1] * _free_space(law, d2) * f_hi
    q_lo, q_hi = _quad_range(p_lo, p_hi)
    k1 = delta * bk
    l1_hi = k1 * q_hi * inv_lo
    l1_lo = k1 * q_lo * inv_hi
    c_lo, c_hi = _cubic_range(p_lo, p_hi)
    k2 = k1 * bk
    l2_hi = k2 * c_hi * (inv_lo if c_hi >= 0.0 else inv_hi) - l1_lo * l1_lo
    l2_lo = k2 * c_lo * (inv_hi if c_lo >= 0.0 else inv_lo) - l1_hi * l1_hi
    # the eigenvalues of D Hess log g: those of [[alpha, -L'], [-L', L'' - alpha]] (radial, elevation) and
    # -(alpha + L' tan theta) (azimuth); the largest is increasing in |L'| and L'', the largest of the negated
    # 2x2 block increasing in |L'| and decreasing in L''
    inv_d2 = 1.0 / d2
    up = (0.5 * l2_hi + math.sqrt((alpha - 0.5 * l2_hi) ** 2 + l1_hi * l1_hi)) * inv_d2
    tan_hi = z_hi / h_near if h_near > 0.0 else math.inf
    down = max(-0.5 * l2_lo + math.sqrt((alpha - 0.5 * l2_lo) ** 2 + l1_hi * l1_hi), alpha + l1_hi * tan_hi) * inv_d2
    return g_lo, g_hi, up, down, max(up, down), (alpha * alpha + l1_hi * l1_hi) * inv_d2


def _unit_hessian_min(law, theta):
    """Smallest eigenvalue of the path loss's Hessian at unit distance and elevation ``theta`` (radians),
    times ``rho`` (``l = rho / g``): module docstring, "Path loss"."""
    alpha = law[2]
    f, l1, l2 = _excess(law, theta)
    hh = 1.0 / f                        # H = 1 / F, H' = -L' H, H'' = (L'^2 - L'') H
    h1 = -l1 * hh
    h2 = (l1 * l1 - l2) * hh
    p, r, q = alpha * (alpha - 1.0) * hh, (alpha - 1.0) * h1, h2 + alpha * hh
    plane = 0.5 * (p + q) - np.sqrt(0.25 * (p - q) ** 2 + r * r)
    azimuth = alpha * hh - h1 * np.tan(theta)
    return np.minimum(plane, azimuth)


# --------------------------------------------------------------------------- #
# the model
# --------------------------------------------------------------------------- #
@dataclass(frozen=True, repr=False)
class ProbabilisticLoS(ChannelModel):
    """Average gain under the probabilistic LoS model (module docstring).

    Parameters
    ----------
    alpha : path-loss exponent (2..4).
    rho : gain per watt at unit distance (``beta_0 / sigma^2``, per the length unit used).
    los_a, los_b : the S-curve parameters ``a``, ``b`` of ``P_LoS`` (``b`` per degree).
    los_excess_db, nlos_excess_db : the mean excess losses ``eta_LoS < eta_NLoS`` (dB).
    environment : the named environment the values come from (None for custom values).
    """

    alpha: float
    rho: float
    los_a: float
    los_b: float
    los_excess_db: float
    nlos_excess_db: float
    environment: str | None = None

    name = "probabilistic-los"
    smooth_at_axis = False
    config_choices = {"environment": (DEFAULT_ENVIRONMENT, *(e for e in ENVIRONMENTS if e != DEFAULT_ENVIRONMENT))}
    config_keys = {
        "environment": f"one of {', '.join(repr(e) for e in ENVIRONMENTS)} (default {DEFAULT_ENVIRONMENT!r})",
        "los_a": "number > 0: the S-curve's a (overrides the environment's)",
        "los_b": "number > 0: the S-curve's b per degree (overrides the environment's)",
        "los_excess_db": "number (dB): mean excess loss under LoS, below nlos_excess_db",
        "nlos_excess_db": "number (dB): mean excess loss without LoS, above los_excess_db",
    }

    @classmethod
    def from_config(cls, alpha: float, rho: float, options: Mapping[str, Any]) -> "ProbabilisticLoS":
        environment = check_choice("channel.environment", options.get("environment", DEFAULT_ENVIRONMENT),
                                   tuple(ENVIRONMENTS))
        a, b, eta_los, eta_nlos = ENVIRONMENTS[environment]
        values = {"los_a": a, "los_b": b, "los_excess_db": eta_los, "nlos_excess_db": eta_nlos}
        for key in values:
            if key in options:
                values[key] = check_number(f"channel.{key}", options[key])
        for key in ("los_a", "los_b"):
            if not 0.0 < values[key] <= 1e3:
                raise ScenarioError(f"channel.{key}", f"{values[key]:g} is outside (0, 1000]; give the S-curve "
                                                       f"parameter of P_LoS (e.g. {ENVIRONMENTS[environment][0 if key == 'los_a' else 1]:g} for {environment})")
        for key in ("los_excess_db", "nlos_excess_db"):
            if not -50.0 <= values[key] <= 100.0:
                raise ScenarioError(f"channel.{key}", f"{values[key]:g} dB is outside [-50, 100]; give a mean excess loss in dB")
        if not values["los_excess_db"] < values["nlos_excess_db"]:
            raise ScenarioError("channel.los_excess_db", f"{values['los_excess_db']:g} dB is not below "
                                f"channel.nlos_excess_db = {values['nlos_excess_db']:g} dB; a LoS link loses less than a "
                                "blocked one (the gain must fall with the distance)")
        return cls(alpha=alpha, rho=rho, environment=environment, **values)

    def config(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        if self.environment is not None:
            out["environment"] = self.environment
        base = ENVIRONMENTS.get(self.environment or "", None)
        for i, key in enumerate(("los_a", "los_b", "los_excess_db", "nlos_excess_db")):
            value = float(getattr(self, key))
            if base is None or value != base[i]:
                out[key] = value
        return out

    @classmethod
    def from_environment(cls, environment: str, *, alpha: float, rho: float, **overrides: float) -> "ProbabilisticLoS":
        """The model of a named environment (:data:`ENVIRONMENTS`), with optional parameter overrides."""
        a, b, eta_los, eta_nlos = ENVIRONMENTS[environment]
        values = dict(los_a=a, los_b=b, los_excess_db=eta_los, nlos_excess_db=eta_nlos)
        values.update({k: float(v) for k, v in overrides.items() if v is not None})
        return cls(alpha=alpha, rho=rho, environment=environment, **values)

    def parameters(self) -> tuple[float, ...]:
        return (self.los_a, self.los_b, 10.0 ** (-self.los_excess_db / 10.0), 10.0 ** (-self.nlos_excess_db / 10.0))

    def rescaled(self, length_unit_m: float) -> "ProbabilisticLoS":
        from dataclasses import replace

        return replace(self, rho=self.rho / float(length_unit_m) ** self.alpha)

    def describe(self) -> dict[str, Any]:
        out: dict[str, Any] = {"channel_model": self.name}
        if self.environment is not None:
            out["environment"] = self.environment
        out.update(path_loss_exponent=float(self.alpha), los_a=float(self.los_a), los_b=float(self.los_b),
                   los_excess_db=float(self.los_excess_db), nlos_excess_db=float(self.nlos_excess_db))
        return out

    def los_probability(self, elevation_deg: np.ndarray) -> np.ndarray:
        """``P_LoS`` at elevation angles in degrees."""
        return los_probability(self.law(), np.radians(np.asarray(elevation_deg, dtype=float)))

    def _max_log_slope(self) -> float:
        """A bound of ``L'`` over every elevation (interval bound over ``[0, 90]`` degrees)."""
        law = self.law()
        p_lo, p_hi = (float(los_probability(law, t)) for t in (0.0, 0.5 * math.pi))
        _, q_hi = _quad_range(p_lo, p_hi)
        return (law[5] - law[6]) * law[4] * _DEG * q_hi / (law[6] + (law[5] - law[6]) * p_lo)

    def log_gain_lipschitz(self, z_min: float) -> float:
        """``|d log g / dh| = (alpha h + L' z) / D <= (alpha / 2 + max L') / z``."""
        return (0.5 * self.alpha + self._max_log_slope()) / z_min

    def max_horizontal_gradient_box(self, s_near, s_far, z_lo, z_hi, power=1.0):
        """``|dg/dh| = g (alpha h + L' z) / D``: at most the box's largest gain times
        ``min(alpha h_far / D_min, alpha / (2 z_lo)) + max L' min(z_hi / D_min, 1 / z_lo)`` (vectorised)."""
        law = self.law()
        s_near = np.asarray(s_near, dtype=float)
        s_far = np.broadcast_to(np.asarray(s_far, dtype=float), s_near.shape)
        _, hi = self.box_gain_range(s_near, s_far, z_lo, z_hi, power)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            p_hi = los_probability(law, np.arctan2(z_hi, np.sqrt(s_near)))
            p_lo = los_probability(law, np.arctan2(z_lo, np.sqrt(s_far)))
            q_hi = np.where((p_lo <= 0.5) & (p_hi >= 0.5), 0.25, np.maximum(p_lo * (1.0 - p_lo), p_hi * (1.0 - p_hi)))
            l1 = (law[5] - law[6]) * law[4] * _DEG * q_hi / (law[6] + (law[5] - law[6]) * p_lo)
            d2 = s_near + z_lo * z_lo
            slope = (np.minimum(self.alpha * np.sqrt(s_far) / d2, self.alpha / (2.0 * z_lo))
                     + l1 * np.minimum(z_hi / d2, 1.0 / z_lo))
        return hi * slope

    def path_loss_negative_curvature(self, z_lo: float, z_hi: float, h_max: float) -> float:
        """``d_max^(alpha-2) max(0, -min m(theta))`` over the elevations ``[atan(z_lo / h_max), 90]`` degrees
        (``m`` the unit-distance eigenvalue bound of the module docstring), sampled every 0.005 degrees with a
        10 % margin; 0 when the path loss is convex there with a margin of 1e-3 of its scale."""
        theta_min = math.atan2(z_lo, max(h_max, 1e-12))
        theta = np.linspace(theta_min, 0.5 * math.pi, max(64, int((0.5 * math.pi - theta_min) * _DEG / 0.005)))
        m = _unit_hessian_min(self.law(), theta)
        scale = float(np.max(np.abs(_unit_hessian_min(self.law(), np.array([0.5 * math.pi])))))
        worst = float(np.min(m))
        if worst >= 1e-3 * scale:
            return 0.0
        d_max = math.hypot(h_max, z_hi)
        return 1.1 * max(-worst, 1e-3 * scale) * max(d_max, 1e-12) ** (self.alpha - 2.0)


ProbabilisticLoS.primitives = sys.modules[__name__]
MODEL = ProbabilisticLoS
