"""SNRs and secrecy rates (Section II, eqs. (6)-(12)), vectorised over positions, for the scenario's channel.

Conventions
-----------
* ``positions`` is an array of shape ``(..., 3)`` holding UAV positions ``(x, y, z)`` in m.
* Node arrays have shape ``(M, 2)`` (horizontal positions in m).
* Gains ``g`` are channel power-to-noise ratios per watt of transmit power, from the scenario's gain law
  (:func:`gain_model`: ``g = beta_0 / (sigma^2 d^alpha)``, eqs. (1)-(2) divided by sigma^2, under the paper's
  free-space model; :mod:`uav_secrecy.channels` has the others), so an SNR is ``g * p_w``.
* Rates are in bps/Hz.

Example
-------
>>> import numpy as np
>>> from uav_secrecy import load_scenario
>>> from uav_secrecy.channel import secrecy_rate
>>> sc = load_scenario("paper")
>>> round(float(secrecy_rate(sc, np.array([0.0, 434.9, 150.0]), 1.0)), 3)
2.484
"""

from __future__ import annotations

import numpy as np

from .channels import ChannelModel
from .channels.free_space import FreeSpace
from .gains import squared_distances
from .scenario import Scenario
from .validation import check_choice
from .vocabulary import EAVESDROPPER_MODES

__all__ = [
    "channel_fields",
    "channel_gain",
    "eavesdropper_gain",
    "eavesdropper_offsets",
    "eavesdropper_snr",
    "gain_model",
    "receiver_offsets",
    "legitimate_gain",
    "receiver_snr",
    "secrecy_rate",
    "secrecy_rate_from_gains",
    "average_secrecy_rate",
    "squared_distances",
]

_LN2 = np.log(2.0)


def channel_gain(positions: np.ndarray, nodes: np.ndarray, alpha: float, snr_per_watt_at_1m: float) -> np.ndarray:
    """The paper's free-space gain per watt, eqs. (1)-(2): ``rho / (||q-w||^2 + z^2)^(alpha/2)``
    (:class:`uav_secrecy.channels.free_space.FreeSpace`). Output shape ``(..., M)``, unit 1/W."""
    return FreeSpace(alpha, snr_per_watt_at_1m).gain(positions, nodes)


def gain_model(scenario: Scenario) -> ChannelModel:
    """The scenario's gain law in metres (``rho = snr_per_watt_at_1m``): ``scenario.channel.gain_model()``."""
    return scenario.channel.gain_model()


def channel_fields(scenario: Scenario) -> dict[str, str | None]:
    """``{"channel_model": ..., "environment": ...}`` of the scenario's gain law, for the results' JSON
    (``environment`` None when the law has none)."""
    desc = gain_model(scenario).describe()
    return {"channel_model": desc["channel_model"], "environment": desc.get("environment")}


def receiver_offsets(scenario: Scenario, robust: bool = True) -> np.ndarray | None:
    """``+r_k``: each receiver's worst case is the farthest point of its uncertainty disk (None when exact)."""
    r = scenario.nodes.receiver_uncertainty_m
    return r if robust and np.any(r > 0) else None


def eavesdropper_offsets(scenario: Scenario, robust: bool = True) -> np.ndarray | None:
    """``-r_j``: each eavesdropper's worst case is the nearest point of its uncertainty disk (None when exact)."""
    r = scenario.nodes.eavesdropper_uncertainty_m
    return -r if robust and np.any(r > 0) else None


def _resolve_mode(scenario: Scenario, mode: str | None) -> str:
    return check_choice("mode", scenario.nodes.eavesdropper_mode if mode is None else mode, EAVESDROPPER_MODES)


def legitimate_gain(scenario: Scenario, positions: np.ndarray, *, robust: bool = True) -> np.ndarray:
    """CoMP/MRC gain at the GRs, ``a = sum_k g_bk`` (eq. (8) per watt). Output ``(...)``.

    With uncertainty radii (``robust``, the default) the worst case over the disks: every GR at the farthest
    point of its disk (the sum decreases in each distance, and the disks are independent)."""
    return gain_model(scenario).gain(positions, scenario.nodes.receivers,
                                     receiver_offsets(scenario, robust)).sum(axis=-1)


def eavesdropper_gain(scenario: Scenario, positions: np.ndarray, mode: str | None = None, *,
                      robust: bool = True) -> np.ndarray:
    """Effective eavesdropping gain ``b``: ``max_j g_ej`` (Type I, eq. (9)) or ``sum_j g_ej`` (Type II, eq. (11)).

    Zero when there are no eavesdroppers (J = 0). With uncertainty radii (``robust``, the default) the worst
    case: every eavesdropper at the point of its disk nearest the UAV (both max and sum increase in each
    gain, and the disks are independent). Output ``(...)``.
    """
    mode = _resolve_mode(scenario, mode)
    positions = np.asarray(positions, dtype=float)
    if scenario.nodes.num_eavesdroppers == 0:
        return np.zeros(positions.shape[:-1])
    g = gain_model(scenario).gain(positions, scenario.nodes.eavesdroppers, eavesdropper_offsets(scenario, robust))
    return g.max(axis=-1) if mode == "non-colluding" else g.sum(axis=-1)


def receiver_snr(scenario: Scenario, positions: np.ndarray, power_w: np.ndarray | float) -> np.ndarray:
    """Received SNR at the cooperating GRs with MRC, eq. (8): ``gamma_b = sum_k g_bk p``."""
    return legitimate_gain(scenario, positions) * np.asarray(power_w, dtype=float)


def eavesdropper_snr(scenario: Scenario, positions: np.ndarray, power_w: np.ndarray | float,
                     mode: str | None = None) -> np.ndarray:
    """Eavesdropping SNR, eq. (9) (non-colluding, max) or eq. (11) (colluding, MRC sum)."""
    return eavesdropper_gain(scenario, positions, mode) * np.asarray(power_w, dtype=float)


def secrecy_rate_from_gains(a: np.ndarray, b: np.ndarray, power_w: np.ndarray | float, clip: bool = True) -> np.ndarray:
    """``log2(1 + a p) - log2(1 + b p)``, with ``[.]^+`` when ``clip`` (eqs. (10), (12)).

    ``clip=False`` gives the smooth R-bar of eqs. (16)/(20).
    """
    p = np.asarray(power_w, dtype=float)
    rate = (np.log1p(a * p) - np.log1p(b * p)) / _LN2
    return np.maximum(rate, 0.0) if clip else rate


def secrecy_rate(scenario: Scenario, positions: np.ndarray, power_w: np.ndarray | float,
                 mode: str | None = None, clip: bool = True, *, robust: bool = True) -> np.ndarray:
    """Secrecy rate in bps/Hz at each position, eq. (10) (Type I) or eq. (12) (Type II).

    Parameters
    ----------
    scenario : Scenario
    positions : array ``(..., 3)``, m
    power_w : float or array broadcastable to ``(...)``, W
    mode : ``"non-colluding"`` | ``"colluding"`` | None (scenario's mode)
    clip : apply ``[.]^+`` (True) or return R-bar (False)
    robust : with uncertainty radii in the scenario, the exact worst case over the disks (True) or the rate
        at the estimated positions (False, the "nominal" rate); no difference without radii

    Output
    ------
    array ``(...)``, bps/Hz
    """
    a = legitimate_gain(scenario, positions, robust=robust)
    b = eavesdropper_gain(scenario, positions, mode, robust=robust)
    return secrecy_rate_from_gains(a, b, power_w, clip=clip)


def average_secrecy_rate(scenario: Scenario, trajectory: np.ndarray, power_w: np.ndarray,
                         mode: str | None = None, *, robust: bool = True) -> float:
    """Objective of (P2-i): ``(1/N) sum_n R(q[n], z[n], p[n])`` with ``[.]^+`` (worst case per slot with radii).

    Input: trajectory ``(N, 3)`` m (slots 1..N), power ``(N,)`` W.
    """
    return float(np.mean(secrecy_rate(scenario, trajectory, power_w, mode=mode, clip=True, robust=robust)))
