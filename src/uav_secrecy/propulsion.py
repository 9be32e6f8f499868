"""Propulsion power and energy of a rotary-wing UAV (Zeng, Xu & Zhang, IEEE TWC 2019, eq. (12)) and its SCA bound.

A move of one slot ``t`` with horizontal speed ``v`` and vertical speed ``v_z`` costs ``t P(v, v_z)`` with

    P(v, v_z) = P0 (1 + 3 v^2 / U^2) + P_i (sqrt(1 + v^4 / (4 v0^4)) - v^2 / (2 v0^2))^(1/2)
                + (1/2) d0 rho s A v^3 + W max(v_z, 0),

(blade profile, induced, parasite and climbing power; hovering costs ``P0 + P_i``). A plan's propulsion energy is
``t`` times the sum of ``P`` over its moves. The induced term is not convex in ``v``; :func:`surrogate_move_energy_j`
is the upper bound the SCA back ends use (``docs/model.md``, "Propulsion energy"), tight at the current moves.

Example
-------
>>> m = PropulsionModel()
>>> round(m.hover_power_w, 2), round(m.min_power_speed_mps(), 2)
(168.49, 10.21)
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from .validation import ScenarioError, check_number, did_you_mean

__all__ = ["PropulsionModel", "induced_ratio", "least_energy_moves", "surrogate_move_energy_j"]

#: ``[uav.propulsion]`` key -> (symbol, what it is, smallest allowed value, whether that value is excluded)
KEYS: dict[str, tuple[str, str, float, bool]] = {
    "blade_profile_power_w": ("P0", "blade profile power in hover (W)", 0.0, False),
    "induced_power_w": ("P_i", "induced power in hover (W)", 0.0, False),
    "tip_speed_mps": ("U_tip", "rotor blade tip speed (m/s)", 0.0, True),
    "mean_induced_velocity_mps": ("v0", "mean rotor induced velocity in hover (m/s)", 0.0, True),
    "fuselage_drag_ratio": ("d0", "fuselage drag ratio", 0.0, False),
    "air_density_kg_m3": ("rho", "air density (kg/m^3)", 0.0, False),
    "rotor_solidity": ("s", "rotor solidity", 0.0, False),
    "rotor_disc_area_m2": ("A", "rotor disc area (m^2)", 0.0, False),
    "weight_n": ("W", "aircraft weight (N), the climbing power per m/s", 0.0, False),
}


def induced_ratio(c: np.ndarray | float) -> np.ndarray | float:
    """``y = (sqrt(1 + c^2/4) - c/2)^(1/2)`` with ``c = v^2 / v0^2``: the induced power over its hover value, written
    ``(1 / (sqrt(1 + c^2/4) + c/2))^(1/2)`` (no cancellation at high speed). ``y`` is the positive root of
    ``y^-2 - y^2 = c``."""
    return np.sqrt(1.0 / (np.sqrt(1.0 + 0.25 * np.square(c)) + 0.5 * np.asarray(c)))


@dataclass(frozen=True)
class PropulsionModel:
    """Zeng et al. 2019's rotary-wing power model, Table I defaults; the ``[uav.propulsion]`` table of a scenario.

    Attributes are the table's keys (:data:`KEYS`). ``parasite_coefficient`` is ``d0 rho s A / 2`` (W s^3/m^3).
    """

    blade_profile_power_w: float = 79.86
    induced_power_w: float = 88.63
    tip_speed_mps: float = 120.0
    mean_induced_velocity_mps: float = 4.03
    fuselage_drag_ratio: float = 0.6
    air_density_kg_m3: float = 1.225
    rotor_solidity: float = 0.05
    rotor_disc_area_m2: float = 0.503
    weight_n: float = 20.0

    @classmethod
    def from_table(cls, table: Any, key: str = "uav.propulsion") -> "PropulsionModel":
        """Validate a ``[uav.propulsion]`` table (omitted keys take the defaults; ``{}`` is all defaults)."""
        if not isinstance(table, Mapping):
            raise ScenarioError(key, f"must be a table [{key}], got {type(table).__name__}; write [{key}] with its keys")
        values = {}
        for name, value in table.items():
            if name not in KEYS:
                hint = did_you_mean(str(name), KEYS) or f"allowed keys: {', '.join(KEYS)}"
                raise ScenarioError(f"{key}.{name}", f"unknown key; {hint}")
            _, what, low, strict = KEYS[name]
            values[name] = check_number(f"{key}.{name}", value, minimum=low, strict_minimum=strict)
        return cls(**values)

    def to_table(self) -> dict[str, float]:
        """The ``[uav.propulsion]`` table (every key written out)."""
        return {f.name: float(getattr(self, f.name)) for f in dataclasses.fields(self)}

    @property
    def parasite_coefficient(self) -> float:
        return 0.5 * self.fuselage_drag_ratio * self.air_density_kg_m3 * self.rotor_solidity * self.rotor_disc_area_m2

    @property
    def hover_power_w(self) -> float:
        """``P(0, 0) = P0 + P_i`` (W)."""
        return self.blade_profile_power_w + self.induced_power_w

    def horizontal_power_w(self, v: np.ndarray | float) -> np.ndarray:
        """Eq. (12) of Zeng et al.: the power (W) of level flight at ``v`` (m/s)."""
        v = np.asarray(v, dtype=float)
        c = np.square(v / self.mean_induced_velocity_mps)
        return (self.blade_profile_power_w * (1.0 + 3.0 * np.square(v / self.tip_speed_mps))
                + self.induced_power_w * induced_ratio(c) + self.parasite_coefficient * v ** 3)

    def power_w(self, v: np.ndarray | float, vz: np.ndarray | float) -> np.ndarray:
        """``P(v, v_z)`` (W): level flight plus ``W max(v_z, 0)``."""
        return self.horizontal_power_w(v) + self.weight_n * np.maximum(np.asarray(vz, dtype=float), 0.0)

    def move_energy_j(self, moves_m: np.ndarray, slot_s: float) -> np.ndarray:
        """Energy (J) of each move ``(dx, dy, dz)`` (m) flown in one slot of ``slot_s`` s."""
        moves_m = np.asarray(moves_m, dtype=float)
        v = np.hypot(moves_m[..., 0], moves_m[..., 1]) / slot_s
        return slot_s * self.power_w(v, moves_m[..., 2] / slot_s)

    def record(self) -> np.ndarray:
        """``(P0, P_i, U_tip, v0, d0 rho s A / 2, W)`` as float64, for the compiled kernels."""
        return np.array([self.blade_profile_power_w, self.induced_power_w, self.tip_speed_mps,
                         self.mean_induced_velocity_mps, self.parasite_coefficient, self.weight_n])

    def min_power_speed_mps(self, v_max: float | None = None) -> float:
        """Speed (m/s, at most ``v_max``) of least level-flight power: a dense grid, then golden-section search."""
        hi = float(v_max) if v_max is not None else 10.0 * (self.mean_induced_velocity_mps + self.tip_speed_mps)
        return _argmin(self.horizontal_power_w, 0.0, hi)


def _argmin(fn, lo: float, hi: float) -> float:
    """Minimiser of ``fn`` on ``[lo, hi]`` (grid of 2001 points, then golden sections around the best)."""
    if hi <= lo:
        return lo
    grid = np.linspace(lo, hi, 2001)
    i = int(np.argmin(fn(grid)))
    a, b = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    g = (math.sqrt(5.0) - 1.0) / 2.0
    for _ in range(80):
        c, d = b - g * (b - a), a + g * (b - a)
        if fn(c) <= fn(d):
            b = d
        else:
            a = c
    x = 0.5 * (a + b)
    return float(x if fn(x) <= fn(grid[i]) else grid[i])


def least_energy_moves(model: PropulsionModel, displacement_m: np.ndarray, moves: int, slot_s: float,
                       max_step_m: float) -> np.ndarray:
    """``(moves, 2)`` horizontal moves (m) from the start to the end of least level-flight energy: all of one length
    ``d = t v``, ``v`` the least-power speed in ``[|D| / (moves t), V / t]`` (a straight line when ``d`` is the
    chord's share, else a zig-zag about it). With ``P`` convex above its least-power speed (the defaults: ``P`` is
    concave only below 4.06 m/s, the least-power speed is 10.21 m/s), this is the least energy of any plan:
    ``sum_i g(d_i) >= moves * g(max(|D| / moves, d*))`` for the convex envelope ``g`` of ``d -> t P(d / t)``, equal to
    ``t P`` above ``d*`` (``docs/model.md``)."""
    disp = np.asarray(displacement_m, dtype=float).reshape(2)
    dist = float(np.hypot(*disp))
    u = disp / dist if dist > 0 else np.array([1.0, 0.0])
    chord = dist / moves
    if moves == 1:
        return disp[None, :].copy()
    v = _argmin(model.horizontal_power_w, chord / slot_s, max_step_m / slot_s)
    d = max(v * slot_s, chord)
    if d <= chord * (1.0 + 1e-12):
        return np.repeat(disp[None, :] / moves, moves, axis=0)
    straight = moves % 2          # an odd count flies one move along the chord
    cos_t = (dist - straight * d) / ((moves - straight) * d)
    sin_t = math.sqrt(max(1.0 - cos_t * cos_t, 0.0))
    perp = np.array([-u[1], u[0]])
    sign = np.where(np.arange(moves - straight) % 2 == 0, 1.0, -1.0)
    zig = d * (cos_t * u[None, :] + (sign * sin_t)[:, None] * perp[None, :])
    return np.vstack([zig, d * u[None, :]]) if straight else zig


def _psi(r: np.ndarray, yc: np.ndarray) -> np.ndarray:
    """The root ``y > 0`` of ``y^-2 - 2 y_c y = r``: Newton on ``F = 2 y_c y^3 + r y^2 - 1`` from a point above the
    root (``F >= 0`` there: ``min(r^-1/2, (2 y_c)^-1/3)`` for ``r >= 0``, ``max(-r / y_c, y_c^-1/3)`` else), where
    ``F`` is increasing and convex, so the iterates decrease to the root."""
    r = np.asarray(r, dtype=float)
    yc = np.broadcast_to(np.asarray(yc, dtype=float), r.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        y = np.where(r >= 0, np.minimum(1.0 / np.sqrt(r), np.cbrt(0.5 / yc)), np.maximum(-r / yc, np.cbrt(1.0 / yc)))
    for _ in range(100):
        step = (y * y * (2.0 * yc * y + r) - 1.0) / (y * (6.0 * yc * y + 2.0 * r))
        y = y - step
        if np.all(np.abs(step) <= 1e-15 * y):
            break
    return y


def surrogate_move_energy_j(model: PropulsionModel, moves_m: np.ndarray, current_m: np.ndarray,
                            slot_s: float) -> np.ndarray:
    """The SCA upper bound (J) of each move's energy at ``moves_m`` ``(..., 3)``, expanded at the current moves
    ``current_m`` (tight there): the induced ratio ``y`` is replaced by the root of
    ``y^-2 = y_c^2 + 2 y_c (y - y_c) + l``, where ``l`` is the tangent of ``c = |dq|^2 / (t v0)^2`` at the current
    move and ``y_c`` the current ratio (Zeng et al. 2019's slack with ``y^2`` and ``v^2`` linearised; ``docs/model.md``)."""
    t = float(slot_s)
    moves_m, current_m = np.asarray(moves_m, dtype=float), np.asarray(current_m, dtype=float)
    dq, dqc = moves_m[..., :2], current_m[..., :2]
    scale = 1.0 / (t * model.mean_induced_velocity_mps) ** 2
    yc = induced_ratio(np.sum(dqc * dqc, axis=-1) * scale)
    ell = (2.0 * np.sum(dqc * dq, axis=-1) - np.sum(dqc * dqc, axis=-1)) * scale
    v = np.hypot(dq[..., 0], dq[..., 1]) / t
    p = (model.blade_profile_power_w * (1.0 + 3.0 * np.square(v / model.tip_speed_mps))
         + model.induced_power_w * _psi(ell - yc * yc, yc) + model.parasite_coefficient * v ** 3
         + model.weight_n * np.maximum(moves_m[..., 2] / t, 0.0))
    return t * p
