"""Score any mobile plan against a scenario with location uncertainty: exact worst case and Monte Carlo.

A plan (trajectory ``(N, 3)`` m and power ``(N,)`` W, e.g. the output of ``uav-secrecy mobile --json``) is
scored three ways against the scenario's nodes, channel and eavesdropper mode:

* **worst case** (exact, closed form): every receiver at the farthest point of its disk and every
  eavesdropper at the nearest one, *per slot* (:func:`uav_secrecy.channel.secrecy_rate` with its default
  ``robust=True``). This is what the robust design maximises; it is guaranteed even against nodes that move
  inside their disks during the mission.
* **nominal**: the nodes at their estimated positions (``robust=False``).
* **Monte Carlo**: ``samples`` draws of node positions, uniform in the disks and *fixed over the whole
  mission* (nodes that stay put), the plan's average secrecy rate for each draw: mean, 5th percentile,
  minimum, and the fraction of draws below the exact worst case (0 up to rounding: the worst case is a
  lower bound per slot, hence for any fixed positions). The gap between the minimum and the worst case
  shows how conservative the per-slot guarantee is for nodes that do not move.

Example
-------
>>> from uav_secrecy import load_scenario, solve_mobile
>>> sc = load_scenario("paper").with_overrides({"nodes.eavesdropper_uncertainty_m": 25.0})
>>> ev = evaluate_plan(sc, solve_mobile(sc), samples=200, seed=1)
>>> ev.monte_carlo["min"] >= ev.worst_case_average_secrecy_rate_bps_hz - 1e-12
True
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .channel import gain_model, secrecy_rate, secrecy_rate_from_gains
from .channels import ChannelModel
from .results import ResultBase
from .scenario import Scenario, ScenarioError, load_scenario
from .validation import check_choice, check_integer
from .vocabulary import EAVESDROPPER_MODES

__all__ = ["PlanEvaluation", "evaluate_plan", "load_plan", "sample_disk"]

_CHUNK = 1 << 21  # elements per temporary array of the Monte Carlo


@dataclass
class PlanEvaluation(ResultBase):
    """Scores of one plan (bps/Hz, averages over the slots). ``status`` 0 always (a plan can always be
    scored); ``message`` summarises the result."""

    worst_case_average_secrecy_rate_bps_hz: float
    nominal_average_secrecy_rate_bps_hz: float
    monte_carlo: dict[str, float | int]
    eavesdropper_mode: str
    eavesdropper_uncertainty_m: list[float]
    receiver_uncertainty_m: list[float]
    slots: int
    status: int = 0
    message: str = ""
    scenario: Scenario | None = field(default=None, repr=False, metadata={"json": False})

    @property
    def success(self) -> bool:
        return self.status == 0


def load_plan(plan: Any) -> tuple[np.ndarray, np.ndarray]:
    """``(trajectory (N, 3) m, power (N,) W)`` from a MobileResult, a ``mobile --json`` dict, or a JSON file."""
    if isinstance(plan, (str, Path)):
        path = Path(plan)
        if not path.is_file():
            raise ScenarioError("PLAN", f"plan file '{path}' does not exist; write one with `uav-secrecy mobile "
                                        "SCENARIO --json > plan.json` or `--out plan.json`")
        try:
            plan = json.loads(path.read_text(encoding="utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ScenarioError("PLAN", f"'{path}' is not JSON ({' '.join(str(exc).split())[:80]}); give the output "
                                        "of `uav-secrecy mobile --json`") from None
    if hasattr(plan, "trajectory_m") and hasattr(plan, "power_w"):
        plan = {"trajectory_m": plan.trajectory_m, "power_w": plan.power_w}
    if not isinstance(plan, Mapping) or "trajectory_m" not in plan or "power_w" not in plan:
        raise ScenarioError("PLAN", "needs the keys trajectory_m and power_w (the `uav-secrecy mobile --json` format)")
    try:
        traj = np.asarray(plan["trajectory_m"], dtype=float)
        power = np.asarray(plan["power_w"], dtype=float)
    except (TypeError, ValueError):
        raise ScenarioError("PLAN", "trajectory_m and power_w must be numbers (an (N, 3) list and an (N,) list)") from None
    if traj.ndim != 2 or traj.shape[1] != 3 or traj.shape[0] < 1:
        raise ScenarioError("PLAN.trajectory_m", f"expected an (N, 3) list of positions in m, got shape {traj.shape}")
    if power.shape != (traj.shape[0],):
        raise ScenarioError("PLAN.power_w", f"expected {traj.shape[0]} powers (one per slot), got shape {power.shape}")
    if not (np.all(np.isfinite(traj)) and np.all(np.isfinite(power))) or np.any(power < 0) or np.any(traj[:, 2] <= 0):
        raise ScenarioError("PLAN", "positions must be finite with altitude > 0 and powers finite and >= 0")
    return traj, power


def sample_disk(rng: np.random.Generator, centres: np.ndarray, radii: np.ndarray, samples: int) -> np.ndarray:
    """``(samples, M, 2)`` points uniform in the disks of the given centres ``(M, 2)`` and radii ``(M,)``."""
    m = centres.shape[0]
    rad = radii[None, :] * np.sqrt(rng.random((samples, m)))
    ang = rng.uniform(0.0, 2.0 * math.pi, (samples, m))
    return centres[None, :, :] + np.stack([rad * np.cos(ang), rad * np.sin(ang)], axis=-1)


def _sampled_gain_sum(model: ChannelModel, traj: np.ndarray, nodes: np.ndarray, reduce: str) -> np.ndarray:
    """``(S, N)`` sum or max over nodes of the gain, for sampled node positions ``(S, M, 2)``."""
    dx = traj[None, :, None, 0] - nodes[:, None, :, 0]
    dy = traj[None, :, None, 1] - nodes[:, None, :, 1]
    g = model.gain_sz(dx * dx + dy * dy, traj[None, :, None, 2])
    return g.sum(axis=-1) if reduce == "sum" else g.max(axis=-1)


def _monte_carlo(scenario: Scenario, traj: np.ndarray, power: np.ndarray, mode: str, samples: int,
                 seed: int) -> np.ndarray:
    """Average secrecy rate of the plan for each of ``samples`` draws of the node positions."""
    rng = np.random.default_rng(seed)
    nodes = scenario.nodes
    model = gain_model(scenario)
    per = max(1, _CHUNK // max(1, traj.shape[0] * (nodes.num_receivers + nodes.num_eavesdroppers)))
    out = np.empty(samples)
    for s0 in range(0, samples, per):
        n = min(per, samples - s0)
        rec = sample_disk(rng, nodes.receivers, nodes.receiver_uncertainty_m, n)
        a = _sampled_gain_sum(model, traj, rec, "sum")
        if nodes.num_eavesdroppers:
            eav = sample_disk(rng, nodes.eavesdroppers, nodes.eavesdropper_uncertainty_m, n)
            b = _sampled_gain_sum(model, traj, eav, "max" if mode == "non-colluding" else "sum")
        else:
            b = np.zeros_like(a)
        out[s0:s0 + n] = secrecy_rate_from_gains(a, b, power[None, :], clip=True).mean(axis=1)
    return out


def evaluate_plan(scenario: Scenario | str | Path, plan: Any, *, samples: int = 1000, seed: int = 0,
                  mode: str | None = None) -> PlanEvaluation:
    """Score ``plan`` against ``scenario`` (its nodes, radii, channel; ``mode`` overrides its eavesdropper mode).

    Parameters
    ----------
    scenario : Scenario, preset name or TOML path (radii in ``[nodes]``; 0 = exactly known).
    plan : MobileResult, a ``mobile --json`` dict, or the path of such a JSON file.
    samples : Monte Carlo draws of node positions (>= 1); seed : their random seed.

    Output
    ------
    PlanEvaluation: ``worst_case_average_secrecy_rate_bps_hz``, ``nominal_average_secrecy_rate_bps_hz`` and
    ``monte_carlo = {"samples", "mean", "p5", "min", "below_worst_case", "seed"}`` (``below_worst_case``: the
    fraction of draws whose rate is below the exact worst case by more than 1e-9 relative).
    """
    scenario = load_scenario(scenario)
    mode = check_choice("mode", scenario.nodes.eavesdropper_mode if mode is None else mode, EAVESDROPPER_MODES)
    samples = check_integer("samples", samples, minimum=1)
    seed = check_integer("seed", seed, minimum=0)
    traj, power = load_plan(plan)
    worst = float(np.mean(secrecy_rate(scenario, traj, power, mode, robust=True)))
    nominal = float(np.mean(secrecy_rate(scenario, traj, power, mode, robust=False)))
    mc = _monte_carlo(scenario, traj, power, mode, samples, seed)
    below = float(np.mean(mc < worst - 1e-9 * max(1.0, abs(worst))))
    stats = {"samples": samples, "mean": float(mc.mean()), "p5": float(np.percentile(mc, 5)), "min": float(mc.min()),
             "below_worst_case": below, "seed": seed}
    msg = (f"worst case {worst:.4f} bps/Hz (guaranteed per slot), nominal {nominal:.4f}; Monte Carlo over {samples} "
           f"fixed node placements: mean {stats['mean']:.4f}, 5th percentile {stats['p5']:.4f}, min {stats['min']:.4f}")
    return PlanEvaluation(worst, nominal, stats, mode, scenario.nodes.eavesdropper_uncertainty_m.tolist(),
                          scenario.nodes.receiver_uncertainty_m.tolist(), int(traj.shape[0]), 0, msg, scenario)
