"""Cooperative jamming: a second UAV that radiates Gaussian noise while the transmitter sends (docs/model.md,
"Cooperative jamming").

The jammer is one more kind of node with one more power variable. In slot ``n`` the transmitter at ``q[n]``
sends with power ``p[n]`` and the jammer at ``q_J[n]`` jams with power ``p_J[n]``; both links use the
scenario's channel model ``g`` (:mod:`uav_secrecy.channels`). With ``gamma_i = p g(q; w_i)`` (the signal's SNR
at node ``i``) and ``eta_i = p_J g(q_J; w_i)`` (the jamming's INR):

* receiver ``k``: ``SINR_k = gamma_k / (1 + (1 - c) eta_k)``, ``c = 1`` when the receivers know and remove the
  jamming (``receivers_cancel_jamming``); CoMP with MRC adds the branch SINRs;
* eavesdropper ``j``: ``SINR_j = gamma_j / (1 + eta_j)``; non-colluding: the largest, colluding: the sum;
* ``R[n] = [log2(1 + sum_k SINR_k) - log2(1 + agg_j SINR_j)]^+`` and the design maximises ``(1/N) sum_n R[n]``.

For a fixed jammer the transmitter's problem is the paper's with every gain scaled by the factors
``w_k = 1 / (1 + (1 - c) eta_k)`` and ``u_j = 1 / (1 + eta_j)`` (:meth:`JammingProblem.transmitter_problem`),
so the transmitter's power step (eq. (28)) and trajectory step are the single-UAV ones.

:class:`JammingProblem` holds the two UAVs' problems in scaled units (:data:`~uav_secrecy.problem.LENGTH_UNIT_M`):
the rate, the constraints of both flights and their separation.

Example
-------
>>> from uav_secrecy import load_scenario
>>> sc = load_scenario("paper-jammer")
>>> jp = JammingProblem.from_scenario(sc)
>>> jp.num_slots, jp.static, round(jp.min_separation * 100, 1)
(100, False, 10.0)
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .problem import LENGTH_UNIT_M, TrajectoryProblem, power_violations
from .scenario import JammerConfig, Scenario, ScenarioError

__all__ = ["JammerSurrogate", "JammingProblem", "check_jamming_scenario"]

_LN2 = float(np.log(2.0))
_GAIN_CACHE_SIZE = 8


def check_jamming_scenario(scenario: Scenario) -> JammerConfig:
    """The scenario's jammer, or a one-line :class:`ScenarioError` when the jamming design cannot take the scenario
    (no ``[jammer]``; location uncertainty, whose worst case over a disk is not separable between the two links)."""
    if scenario.jammer is None:
        raise ScenarioError("jammer", "the scenario has no [jammer] table; add one (start_m, end_m or fixed_m)")
    if scenario.nodes.robust:
        key = ("nodes.eavesdropper_uncertainty_m" if np.any(scenario.nodes.eavesdropper_uncertainty_m > 0)
               else "nodes.receiver_uncertainty_m")
        raise ScenarioError(key, "the jamming design takes known node positions; set the radii to 0 or solve "
                                 "without the jammer (--no-jammer)")
    return scenario.jammer


@dataclass(frozen=True, eq=False)
class JammingProblem:
    """The joint design's data in scaled units.

    Attributes
    ----------
    transmitter : the transmitter's :class:`~uav_secrecy.problem.TrajectoryProblem` (the paper's problem).
    jammer : the jammer's flight as a :class:`~uav_secrecy.problem.TrajectoryProblem` (its start, end, motion limits,
        altitude window and powers; the same nodes and channel), or None for a static jammer.
    fixed : ``(3,)`` scaled position of a static jammer, or None.
    cancel : ``c = 1``: the receivers remove the jamming.
    min_separation : least distance between the two UAVs in every slot (scaled; 0: none).
    jammer_average_power_w, jammer_peak_power_w : the jammer's average and peak power (W).
    """

    transmitter: TrajectoryProblem
    jammer: TrajectoryProblem | None
    fixed: np.ndarray | None
    cancel: bool
    min_separation: float
    jammer_average_power_w: float
    jammer_peak_power_w: float
    _gain_cache: dict = dataclasses.field(default_factory=dict, init=False, repr=False, compare=False)

    @classmethod
    def from_scenario(cls, scenario: Scenario, mode: str | None = None,
                      fixed_altitude_m: float | None = None) -> "JammingProblem":
        """The problem of ``scenario`` (with a ``[jammer]``); ``fixed_altitude_m`` flies the transmitter at one
        altitude (the 2D scheme), the jammer keeps its own window."""
        jc = check_jamming_scenario(scenario)
        tx = TrajectoryProblem.from_scenario(scenario, mode=mode, fixed_altitude_m=fixed_altitude_m)
        L = LENGTH_UNIT_M
        slot = scenario.mission.slot_s
        jam = None
        fixed = None
        if jc.is_static:
            fixed = np.asarray(jc.fixed_m, dtype=float) / L
        else:
            jam = dataclasses.replace(
                tx, start=np.asarray(jc.start_m, dtype=float) / L, end=np.asarray(jc.end_m, dtype=float) / L,
                max_step=jc.max_speed_mps * slot / L, max_climb=jc.max_climb_mps * slot / L,
                max_descent=jc.max_descent_mps * slot / L, z_min=jc.altitude_min_m / L, z_max=jc.altitude_max_m / L,
                average_power_w=jc.average_power_w, peak_power_w=jc.peak_power_w, fixed_altitude=None)
        return cls(tx, jam, fixed, jc.receivers_cancel_jamming, jc.min_separation_m / L, jc.average_power_w,
                   jc.peak_power_w)

    # -- the model ------------------------------------------------------------ #
    @property
    def num_slots(self) -> int:
        return self.transmitter.num_slots

    @property
    def static(self) -> bool:
        """A static jammer: only its power is a variable."""
        return self.jammer is None

    @property
    def leak(self) -> float:
        """``1 - c``: the share of the jamming the receivers suffer."""
        return 0.0 if self.cancel else 1.0

    def jammer_positions(self, jammer_trajectory: np.ndarray | None) -> np.ndarray:
        """``(N, 3)`` jammer positions (the static jammer's point in every slot)."""
        if self.fixed is not None:
            return np.broadcast_to(self.fixed, (self.num_slots, 3))
        return np.asarray(jammer_trajectory, dtype=float)

    def node_gains(self, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per-watt gains ``(N, K)`` to the receivers and ``(N, J)`` to the eavesdroppers from ``positions (N, 3)``
        (copies of the gains of the last few position sets, kept as the alternating optimisation asks for the same
        flights' gains in every step)."""
        positions = np.ascontiguousarray(positions, dtype=float)
        key = (positions.shape, positions.tobytes())
        cache = self._gain_cache
        hit = cache.get(key)
        if hit is None:
            tx = self.transmitter
            hit = (tx.channel.gain(positions, tx.receivers), tx.channel.gain(positions, tx.eavesdroppers))
            if len(cache) >= _GAIN_CACHE_SIZE:
                del cache[next(iter(cache))]
            cache[key] = hit
        return hit[0].copy(), hit[1].copy()

    def interference_factors(self, jammer_trajectory: np.ndarray | None, jammer_power_w: np.ndarray
                             ) -> tuple[np.ndarray, np.ndarray]:
        """``w (N, K) = 1 / (1 + (1 - c) eta_k)`` and ``u (N, J) = 1 / (1 + eta_j)``: the factors on the transmitter's
        gains (``eta = p_J g(q_J)``)."""
        hr, he = self.node_gains(self.jammer_positions(jammer_trajectory))
        pj = np.asarray(jammer_power_w, dtype=float)[:, None]
        return 1.0 / (1.0 + self.leak * hr * pj), 1.0 / (1.0 + he * pj)

    def slot_rates(self, trajectory: np.ndarray, power_w: np.ndarray, jammer_trajectory: np.ndarray | None,
                   jammer_power_w: np.ndarray, clip: bool = True) -> np.ndarray:
        """Per-slot secrecy rate (bps/Hz, ``[.]^+`` when ``clip``): the module docstring's ``R[n]``."""
        gr, ge = self.node_gains(np.asarray(trajectory, dtype=float))
        w, u = self.interference_factors(jammer_trajectory, jammer_power_w)
        p = np.asarray(power_w, dtype=float)
        legit = np.log1p(p * np.sum(gr * w, axis=1))
        if ge.shape[1] == 0:
            eave = np.zeros_like(legit)
        else:
            s = ge * u
            eave = np.log1p(p * (s.max(axis=1) if self.transmitter.mode == "non-colluding" else s.sum(axis=1)))
        rate = (legit - eave) / _LN2
        return np.maximum(rate, 0.0) if clip else rate

    def objective(self, trajectory: np.ndarray, power_w: np.ndarray, jammer_trajectory: np.ndarray | None,
                  jammer_power_w: np.ndarray) -> float:
        """Average secrecy rate (bps/Hz) of the joint plan."""
        return float(np.mean(self.slot_rates(trajectory, power_w, jammer_trajectory, jammer_power_w)))

    def jammer_surrogate(self, trajectory: np.ndarray, power_w: np.ndarray, jammer_trajectory: np.ndarray,
                         jammer_power_w: np.ndarray) -> "JammerSurrogate":
        """The SCA lower bound of the objective in the jammer's positions at the current ``jammer_trajectory``
        (docs/model.md, "Cooperative jamming", step 4): global, concave, tight there."""
        return JammerSurrogate.at(self, trajectory, power_w, jammer_trajectory, jammer_power_w)

    # -- constraints -------------------------------------------------------- #
    def separations(self, trajectory: np.ndarray, jammer_trajectory: np.ndarray | None) -> np.ndarray:
        """``(N,)`` distance between the two UAVs per slot (scaled)."""
        return np.linalg.norm(np.asarray(trajectory, dtype=float) - self.jammer_positions(jammer_trajectory), axis=1)

    def violations(self, trajectory: np.ndarray, power_w: np.ndarray, jammer_trajectory: np.ndarray | None,
                   jammer_power_w: np.ndarray) -> dict[str, float]:
        """Largest violation of every constraint of both UAVs (m / W; <= 0: satisfied): the transmitter's keys
        as :meth:`~uav_secrecy.problem.TrajectoryProblem.violations`, the jammer's prefixed ``jammer_``, and
        ``separation_m``."""
        out = self.transmitter.violations(trajectory, power_w)
        if self.jammer is not None:
            out.update({f"jammer_{k}": v for k, v in self.jammer.violations(jammer_trajectory).items()})
        out.update(self._jammer_power_violations(jammer_power_w))
        if self.min_separation > 0:
            out["separation_m"] = float(np.max(self.min_separation - self.separations(trajectory, jammer_trajectory))
                                        * LENGTH_UNIT_M)
        return out

    def _jammer_power_violations(self, jammer_power_w: np.ndarray) -> dict[str, float]:
        return power_violations(jammer_power_w, self.jammer_peak_power_w, self.jammer_average_power_w, "jammer_")

    def powers_feasible(self, power_w: np.ndarray, jammer_power_w: np.ndarray, tol_w: float = 1e-9) -> bool:
        """The power constraints of both UAVs hold to ``tol_w`` watts (the ``_w`` keys of :meth:`violations`)."""
        tx = self.transmitter
        rows = power_violations(power_w, tx.peak_power_w, tx.average_power_w) | \
            self._jammer_power_violations(jammer_power_w)
        return all(v <= tol_w for v in rows.values())

    def is_feasible(self, trajectory: np.ndarray, power_w: np.ndarray, jammer_trajectory: np.ndarray | None,
                    jammer_power_w: np.ndarray, tol_m: float = 1e-6, tol_w: float = 1e-9) -> bool:
        """Every constraint of both UAVs holds to ``tol_m`` metres and ``tol_w`` watts."""
        v = self.violations(trajectory, power_w, jammer_trajectory, jammer_power_w)
        return all(val <= (tol_w if key.endswith("_w") else tol_m) for key, val in v.items())


def _path_loss_and_gradient(problem: JammingProblem, positions: np.ndarray, nodes: np.ndarray
                            ) -> tuple[np.ndarray, np.ndarray]:
    """Path loss ``l = rho / g`` ``(N, M)`` from ``positions (N, 3)`` to ``nodes (M, 2)`` and its gradient in the
    position ``(N, M, 3)``."""
    d = positions[:, None, :2] - nodes[None, :, :]
    z = np.broadcast_to(positions[:, None, 2], d.shape[:2])
    pl, a, _, lz, _, _ = problem.transmitter.channel.path_loss_terms(np.sum(d * d, axis=-1), z)
    return pl, np.concatenate([a[..., None] * d, lz[..., None]], axis=-1)


@dataclass(frozen=True, eq=False)
class JammerSurrogate:
    """The jammer trajectory step's lower bound (nats), per active slot ``n`` (docs/model.md, step 4):

    ``r_n(q_J) = legit_n(q_J) + eave_n(q_J)`` with, for the eavesdroppers, ``eave_const_n - sum_j eave_coef_nj
    l_j(q_J)`` (colluding) or ``min_j (eave_const_nj - eave_coef_nj l_j(q_J))`` (non-colluding), and for the
    receivers (``c = 0``) ``ln(legit_const_n - sum_k legit_num_nk / L_nk(q_J))`` with the shifted tangent planes
    ``L_nk = plane_value_nk + plane_grad_nk . (q_J - centre_n)`` (``c = 1``: ``legit_const_n`` alone, in nats).
    Slots that are not active contribute 0.
    """

    active: np.ndarray          # (N,) bool
    colluding: bool
    cancel: bool
    centre: np.ndarray          # (N, 3) the current jammer positions (scaled)
    eave_coef: np.ndarray       # (N, J)
    eave_const: np.ndarray      # (N,) colluding, (N, J) non-colluding
    legit_const: np.ndarray     # (N,)
    legit_num: np.ndarray       # (N, K)
    plane_value: np.ndarray     # (N, K): l_k(centre) + kappa
    plane_grad: np.ndarray      # (N, K, 3)
    problem: JammingProblem

    @classmethod
    def at(cls, problem: JammingProblem, trajectory: np.ndarray, power_w: np.ndarray, jammer_trajectory: np.ndarray,
           jammer_power_w: np.ndarray) -> "JammerSurrogate":
        tx = problem.transmitter
        qj = np.asarray(jammer_trajectory, dtype=float)
        gr, ge = problem.node_gains(np.asarray(trajectory, dtype=float))
        p = np.asarray(power_w, dtype=float)[:, None]
        gamma_r, gamma_e = gr * p, ge * p
        kappa = tx.channel.rho * np.asarray(jammer_power_w, dtype=float)[:, None]
        colluding = tx.mode == "colluding"
        lr, lr_grad = _path_loss_and_gradient(problem, qj, tx.receivers)
        le, _ = _path_loss_and_gradient(problem, qj, tx.eavesdroppers)
        se = gamma_e * le / (le + kappa)                     # the eavesdroppers' SINRs, s_j(l_j)
        if colluding:
            S = se.sum(axis=1, keepdims=True)
            coef = gamma_e * kappa / ((le + kappa) ** 2 * (1.0 + S))
            const = -np.log1p(S[:, 0]) + np.sum(coef * le, axis=1)
            eave_now = -np.log1p(S[:, 0])
        else:
            coef = gamma_e * kappa / ((le + kappa) ** 2 * (1.0 + se))
            const = -np.log1p(se) + coef * le
            eave_now = -np.log1p(se.max(axis=1)) if se.shape[1] else np.zeros(qj.shape[0])
        cancel = problem.cancel
        if cancel:
            legit_const = np.log1p(gamma_r.sum(axis=1))
            legit_num = np.zeros_like(gamma_r)
            legit_now = legit_const
        else:
            legit_const = 1.0 + gamma_r.sum(axis=1)
            legit_num = gamma_r * kappa
            legit_now = np.log(legit_const - np.sum(legit_num / (lr + kappa), axis=1))
        active = (legit_now + eave_now > 0.0) & (p[:, 0] > 0.0)
        return cls(active, colluding, cancel, qj.copy(), coef, const, legit_const, legit_num, lr + kappa, lr_grad,
                   problem)

    def slot_values(self, jammer_trajectory: np.ndarray) -> np.ndarray:
        """``(N,)`` the bound per slot (nats; 0 on inactive slots, ``-inf`` outside a plane's domain)."""
        qj = np.asarray(jammer_trajectory, dtype=float)
        tx = self.problem.transmitter
        le, _ = _path_loss_and_gradient(self.problem, qj, tx.eavesdroppers)
        if self.colluding:
            eave = self.eave_const - np.sum(self.eave_coef * le, axis=1)
        else:
            eave = np.min(self.eave_const - self.eave_coef * le, axis=1, initial=np.inf)
            eave = np.where(np.isfinite(eave), eave, 0.0)
        if self.cancel:
            legit = self.legit_const
        else:
            planes = self.plane_value + np.einsum("nkc,nc->nk", self.plane_grad, qj - self.centre)
            with np.errstate(divide="ignore", invalid="ignore"):
                inner = self.legit_const - np.sum(self.legit_num / planes, axis=1)
                legit = np.where(np.all(planes > 0, axis=1) & (inner > 0), np.log(np.maximum(inner, 1e-300)), -np.inf)
        return np.where(self.active, legit + eave, 0.0)

    def value(self, jammer_trajectory: np.ndarray) -> float:
        """The bound of ``sum_n [R_n]^+`` (nats)."""
        return float(np.sum(self.slot_values(jammer_trajectory)))
