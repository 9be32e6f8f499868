"""Independent NumPy transcriptions of the channel laws, written from their papers (not from the package):
the tests check the package's models, kernels and solvers against these.

* free space (Yao & Xu, eqs. (1)-(2)): ``g = rho d^-alpha``;
* probabilistic LoS (Al-Hourani, Kandeepan, Lardner, IEEE WCL 2014), averaged:
  ``P_LoS = 1 / (1 + a exp(-b (theta - a)))`` with ``theta`` the elevation in degrees, and
  ``g = rho d^-alpha [P_LoS 10^(-eta_LoS/10) + (1 - P_LoS) 10^(-eta_NLoS/10)]``.
"""

from __future__ import annotations

import numpy as np

from uav_secrecy.channels.free_space import FreeSpace
from uav_secrecy.channels.probabilistic_los import ProbabilisticLoS

#: the environments of the issue (a, b, eta_LoS dB, eta_NLoS dB)
ENVIRONMENTS = {"suburban": (4.88, 0.43, 0.1, 21.0), "urban": (9.61, 0.16, 1.0, 20.0),
                "dense-urban": (12.08, 0.11, 1.6, 23.0), "highrise-urban": (27.23, 0.08, 2.3, 34.0)}


def gain(model, h, z):
    """The gain of ``model`` (a FreeSpace or ProbabilisticLoS) at horizontal distance ``h`` and altitude ``z``."""
    h = np.asarray(h, dtype=float)
    z = np.asarray(z, dtype=float)
    free = model.rho * (h * h + z * z) ** (-model.alpha / 2)
    if isinstance(model, FreeSpace):
        return free
    theta = np.degrees(np.arctan2(z, h))
    p = 1.0 / (1.0 + model.los_a * np.exp(-model.los_b * (theta - model.los_a)))
    return free * (p * 10 ** (-model.los_excess_db / 10) + (1 - p) * 10 ** (-model.nlos_excess_db / 10))


def node_gains(model, pts, nodes):
    """``(P, M)`` worst-case gains at points ``(P, 3)`` of node rows ``(x, y[, offset])``."""
    nodes = np.asarray(nodes, dtype=float)
    h = np.hypot(pts[:, None, 0] - nodes[None, :, 0], pts[:, None, 1] - nodes[None, :, 1])
    if nodes.shape[1] > 2:
        h = np.maximum(h + nodes[None, :, 2], 0.0)
    return gain(model, h, pts[:, None, 2])


def models(alpha=2.0, rho=1e4):
    """One model of each law (PLoS in every environment), for parametrised tests."""
    out = [FreeSpace(alpha, rho)]
    out += [ProbabilisticLoS.from_environment(env, alpha=alpha, rho=rho) for env in ENVIRONMENTS]
    return out


def random_model(rng, alpha, rho):
    """Free space or a random environment's PLoS (half and half)."""
    if rng.random() < 0.5:
        return FreeSpace(alpha, rho)
    env = list(ENVIRONMENTS)[int(rng.integers(0, len(ENVIRONMENTS)))]
    return ProbabilisticLoS.from_environment(env, alpha=alpha, rho=rho)
