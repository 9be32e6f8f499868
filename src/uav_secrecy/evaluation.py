"""Score any mobile plan against a scenario with location uncertainty: exact worst case and Monte Carlo.

A plan (trajectory ``(N, 3)`` m and power ``(N,)`` W, e.g. the output of ``uav-secrecy mobile --json``) is
scored three ways against the scenario's nodes and channel, in the plan's own eavesdropper mode (recorded in
its JSON; else the scenario's; ``mode=`` overrides both):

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

A plan that breaks the scenario's constraints (slot count, start and end, altitude window, horizontal speed,
climb and descent, peak and average power) is still scored, and each broken constraint is listed in
``violations`` (empty for a feasible plan), so a plan made for another scenario cannot pass unnoticed.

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

from .channel import channel_fields, gain_model, secrecy_rate, secrecy_rate_from_gains
from .channels import ChannelModel
from .results import OMIT_NONE, ResultBase
from .scenario import Scenario, ScenarioError, load_scenario
from .validation import check_choice, check_integer, check_number
from .vocabulary import EAVESDROPPER_MODES

__all__ = ["PlanEvaluation", "evaluate_plan", "load_plan", "plan_violations", "sample_disk"]

_CHUNK = 1 << 21  # elements per temporary array of the Monte Carlo
_FEAS_TOL = 1e-6  # relative slack of the constraint checks (the solvers meet them to about 1e-9)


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
    #: where ``eavesdropper_mode`` came from: ``"plan"`` (recorded in it), ``"scenario"`` or the override
    mode_source: str = "scenario"
    #: the scenario constraints the plan breaks: ``{"constraint", "key", "limit", "worst", "slots", "message"}``
    violations: list[dict[str, Any]] = field(default_factory=list)
    #: the channel model the plan was scored under (the scenario's), and for the probabilistic-LoS law its environment
    channel_model: str = "free-space"
    environment: str | None = field(default=None, metadata=OMIT_NONE)
    #: the channel the plan's JSON says it was designed under, when that is another one (None otherwise)
    designed_channel: str | None = field(default=None, metadata=OMIT_NONE)
    scenario: Scenario | None = field(default=None, repr=False, metadata={"json": False})

    @property
    def success(self) -> bool:
        return self.status == 0


def load_plan(plan: Any) -> tuple[np.ndarray, np.ndarray]:
    """``(trajectory (N, 3) m, power (N,) W)`` from a MobileResult, a ``mobile --json`` dict, or a JSON file."""
    record = _plan_record(plan)
    return record["trajectory_m"], record["power_w"]


#: what a plan may say about its own problem
_RECORDED = ("eavesdropper_mode", "slot_s", "start_m", "end_m", "channel_model", "environment")
#: a jammer's part of a plan (``mobile`` with a ``[jammer]``)
_JAMMER_KEYS = ("jammer_trajectory_m", "jammer_power_w")


def _plan_record(plan: Any) -> dict[str, Any]:
    """The validated plan: ``trajectory_m``, ``power_w`` and whichever of :data:`_RECORDED` it records."""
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
        plan = {k: getattr(plan, k) for k in ("trajectory_m", "power_w", *_RECORDED, *_JAMMER_KEYS) if hasattr(plan, k)}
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
    record: dict[str, Any] = {"trajectory_m": traj, "power_w": power}
    if plan.get("eavesdropper_mode") is not None:
        record["eavesdropper_mode"] = check_choice("PLAN.eavesdropper_mode", plan["eavesdropper_mode"],
                                                   EAVESDROPPER_MODES)
    if plan.get("slot_s") is not None:
        record["slot_s"] = check_number("PLAN.slot_s", plan["slot_s"], minimum=0.0, strict_minimum=True, unit="s")
    if isinstance(plan.get("channel_model"), str):   # the channel it was designed under (said apart when it differs)
        record["channel"] = {"channel_model": plan["channel_model"],
                             "environment": plan["environment"] if isinstance(plan.get("environment"), str) else None}
    if plan.get("jammer_trajectory_m") is not None or plan.get("jammer_power_w") is not None:
        try:
            jt = np.asarray(plan.get("jammer_trajectory_m"), dtype=float)
            jpw = np.asarray(plan.get("jammer_power_w"), dtype=float)
        except (TypeError, ValueError):
            raise ScenarioError("PLAN", "jammer_trajectory_m and jammer_power_w must be numbers") from None
        if jt.shape != traj.shape or jpw.shape != power.shape:
            raise ScenarioError("PLAN.jammer_trajectory_m", f"expected the jammer's {traj.shape[0]} positions and powers "
                                                            f"(one per slot), got shapes {jt.shape} and {jpw.shape}")
        if not (np.all(np.isfinite(jt)) and np.all(np.isfinite(jpw))) or np.any(jpw < 0):
            raise ScenarioError("PLAN", "the jammer's positions must be finite and its powers finite and >= 0")
        record["jammer_trajectory_m"], record["jammer_power_w"] = jt, jpw
    for key in ("start_m", "end_m"):
        if plan.get(key) is not None:
            point = np.asarray(plan[key], dtype=float) if isinstance(plan[key], (list, tuple, np.ndarray)) else None
            if point is None or point.shape != (3,) or not np.all(np.isfinite(point)):
                raise ScenarioError(f"PLAN.{key}", "expected [x, y, z] in m (the `uav-secrecy mobile --json` format)")
            record[key] = point
    return record


def plan_violations(scenario: Scenario | str | Path, plan: Any) -> list[dict[str, Any]]:
    """The constraints of ``scenario`` that ``plan`` breaks (empty for a feasible plan), each as
    ``{"constraint", "key", "limit", "worst", "slots", "message"}`` (``slots``: how many slots or moves break it;
    lengths in m, powers in W). Without a ``[mission]`` only the altitude window is checked."""
    return _violations(load_scenario(scenario), _plan_record(plan))


def _violations(scenario: Scenario, record: dict[str, Any]) -> list[dict[str, Any]]:
    traj, power = record["trajectory_m"], record["power_w"]
    out: list[dict[str, Any]] = []

    def check(constraint: str, key: str, values: np.ndarray, limit: float, text: str) -> None:
        bad = values > limit + _FEAS_TOL * max(1.0, abs(limit))
        if bad.any():
            worst, n = float(values.max()), int(bad.sum())
            out.append({"constraint": constraint, "key": key, "limit": float(limit), "worst": worst, "slots": n,
                        "message": f"{constraint}: " + text.format(worst=worst, n=n, limit=limit)})

    uav, m = scenario.uav, scenario.mission
    z = traj[:, 2]
    check("altitude", "uav.altitude_min_m", np.maximum(uav.altitude_min_m - z, z - uav.altitude_max_m), 0.0,
          f"{{n}} slot(s) up to {{worst:.4g}} m outside [{uav.altitude_min_m:g}, {uav.altitude_max_m:g}] m")
    if m is None:
        return out
    slot_s = record.get("slot_s", m.slot_s)
    if traj.shape[0] != m.num_slots or abs(slot_s - m.slot_s) > 1e-9 * m.slot_s:
        out.append({"constraint": "slots", "key": "mission.duration_s", "limit": float(m.num_slots),
                    "worst": float(traj.shape[0]), "slots": abs(traj.shape[0] - m.num_slots),
                    "message": f"slots: the plan has {traj.shape[0]} slots of {slot_s:g} s, the mission "
                               f"{m.num_slots} of {m.slot_s:g} s"})
    for name, point in (("start", m.start_m), ("end", m.end_m)):
        if f"{name}_m" in record:
            check(name, f"mission.{name}_m", np.array([np.linalg.norm(record[f"{name}_m"] - np.asarray(point))]), 0.0,
                  f"the plan's {name} point is {{worst:.4g}} m from the mission's")
    moves = np.diff(np.vstack([np.asarray(m.start_m, dtype=float), traj, np.asarray(m.end_m, dtype=float)]), axis=0)
    check("horizontal speed", "mission.max_speed_mps", np.hypot(moves[:, 0], moves[:, 1]), m.max_step_m,
          "{n} move(s) of up to {worst:.4g} m in one slot, limit {limit:.4g} m")
    check("climb", "mission.max_climb_mps", moves[:, 2], m.max_climb_step_m,
          "{n} climb(s) of up to {worst:.4g} m in one slot, limit {limit:.4g} m")
    check("descent", "mission.max_descent_mps", -moves[:, 2], m.max_descent_step_m,
          "{n} descent(s) of up to {worst:.4g} m in one slot, limit {limit:.4g} m")
    check("peak power", "mission.peak_power_dbm", power, m.peak_power_w,
          "{n} slot(s) at up to {worst:.4g} W, peak {limit:.4g} W")
    check("average power", "mission.average_power_dbm", np.array([power.mean()]), m.average_power_w,
          "mean {worst:.4g} W, limit {limit:.4g} W")
    jc = scenario.jammer
    if jc is not None and "jammer_trajectory_m" in record and traj.shape[0] == m.num_slots:
        jt, jpw = record["jammer_trajectory_m"], record["jammer_power_w"]
        if jc.is_static:
            check("jammer position", "jammer.fixed_m", np.linalg.norm(jt - np.asarray(jc.fixed_m), axis=1), 0.0,
                  "{n} slot(s) up to {worst:.4g} m from jammer.fixed_m")
        else:
            jz = jt[:, 2]
            check("jammer altitude", "jammer.altitude_min_m", np.maximum(jc.altitude_min_m - jz, jz - jc.altitude_max_m),
                  0.0, f"{{n}} slot(s) up to {{worst:.4g}} m outside [{jc.altitude_min_m:g}, {jc.altitude_max_m:g}] m")
            jm = np.diff(np.vstack([np.asarray(jc.start_m), jt, np.asarray(jc.end_m)]), axis=0)
            check("jammer horizontal speed", "jammer.max_speed_mps", np.hypot(jm[:, 0], jm[:, 1]),
                  jc.max_speed_mps * m.slot_s, "{n} move(s) of up to {worst:.4g} m in one slot, limit {limit:.4g} m")
            check("jammer climb", "jammer.max_climb_mps", jm[:, 2], jc.max_climb_mps * m.slot_s,
                  "{n} climb(s) of up to {worst:.4g} m in one slot, limit {limit:.4g} m")
            check("jammer descent", "jammer.max_descent_mps", -jm[:, 2], jc.max_descent_mps * m.slot_s,
                  "{n} descent(s) of up to {worst:.4g} m in one slot, limit {limit:.4g} m")
        check("jammer peak power", "jammer.peak_power_dbm", jpw, jc.peak_power_w,
              "{n} slot(s) at up to {worst:.4g} W, peak {limit:.4g} W")
        check("jammer average power", "jammer.average_power_dbm", np.array([jpw.mean()]), jc.average_power_w,
              "mean {worst:.4g} W, limit {limit:.4g} W")
        check("separation", "jammer.min_separation_m", jc.min_separation_m - np.linalg.norm(traj - jt, axis=1), 0.0,
              f"{{n}} slot(s) closer than {jc.min_separation_m:g} m, by up to {{worst:.4g}} m")
    return out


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
                  mode: str | None = None, mode_source: str = "override", use_jammer: bool = True) -> PlanEvaluation:
    """Score ``plan`` against ``scenario`` (its nodes, radii, channel) in the plan's recorded eavesdropper mode (else
    the scenario's); ``mode`` overrides it (``mode_source`` names the override in the result, e.g. a CLI flag).

    Parameters
    ----------
    scenario : Scenario, preset name or TOML path (radii in ``[nodes]``; 0 = exactly known).
    plan : MobileResult, a ``mobile --json`` dict, or the path of such a JSON file.
    samples : Monte Carlo draws of node positions (>= 1); seed : their random seed.

    Output
    ------
    PlanEvaluation: ``worst_case_average_secrecy_rate_bps_hz``, ``nominal_average_secrecy_rate_bps_hz``,
    ``monte_carlo = {"samples", "mean", "p5", "min", "below_worst_case", "seed"}`` (``below_worst_case``: the
    fraction of draws whose rate is below the exact worst case by more than 1e-9 relative), the mode scored
    and where it came from, and the scenario constraints the plan violates (:func:`plan_violations`). With the
    scenario's cooperative jammer (``[jammer]``; ``use_jammer=False`` scores without it) the plan's jammer part is
    scored too (:mod:`uav_secrecy.jamming`; known node positions: every score is the exact rate).
    """
    scenario = load_scenario(scenario)
    record = _plan_record(plan)
    if scenario.jammer is not None and use_jammer:
        return _evaluate_jammed(scenario, record, mode, mode_source, samples, seed)
    scenario = scenario.without_jammer()
    if mode is not None:
        mode, source = check_choice("mode", mode, EAVESDROPPER_MODES), mode_source
    elif "eavesdropper_mode" in record:
        mode, source = record["eavesdropper_mode"], "plan"
    else:
        mode, source = scenario.nodes.eavesdropper_mode, "scenario"
    samples = check_integer("samples", samples, minimum=1)
    seed = check_integer("seed", seed, minimum=0)
    traj, power = record["trajectory_m"], record["power_w"]
    worst = float(np.mean(secrecy_rate(scenario, traj, power, mode, robust=True)))
    nominal = float(np.mean(secrecy_rate(scenario, traj, power, mode, robust=False)))
    mc = _monte_carlo(scenario, traj, power, mode, samples, seed)
    below = float(np.mean(mc < worst - 1e-9 * max(1.0, abs(worst))))
    stats = {"samples": samples, "mean": float(mc.mean()), "p5": float(np.percentile(mc, 5)), "min": float(mc.min()),
             "below_worst_case": below, "seed": seed}
    msg = (f"worst case {worst:.4f} bps/Hz (guaranteed per slot), nominal {nominal:.4f}; Monte Carlo over {samples} "
           f"fixed node placements: mean {stats['mean']:.4f}, 5th percentile {stats['p5']:.4f}, min {stats['min']:.4f}")
    violations = _violations(scenario, record)
    if violations:
        msg += f"; the plan violates the scenario ({', '.join(v['constraint'] for v in violations)})"
    channel = channel_fields(scenario)
    scored = _channel_text(channel)
    designed = _channel_text(record["channel"]) if record.get("channel") else None
    designed = designed if designed not in (None, scored) else None
    if designed is not None:
        msg += f"; designed under the {designed} channel, scored under the scenario's {scored}"
    return PlanEvaluation(worst, nominal, stats, mode, scenario.nodes.eavesdropper_uncertainty_m.tolist(),
                          scenario.nodes.receiver_uncertainty_m.tolist(), int(traj.shape[0]), 0, msg, source,
                          violations, **channel, designed_channel=designed, scenario=scenario)


def _channel_text(channel: Mapping[str, Any]) -> str:
    """``"probabilistic-los (urban)"`` or ``"free-space"``."""
    env = channel.get("environment")
    return f"{channel['channel_model']} ({env})" if env else str(channel["channel_model"])


def _evaluate_jammed(scenario: Scenario, record: dict[str, Any], mode: str | None, mode_source: str, samples: int,
                     seed: int) -> PlanEvaluation:
    """:func:`evaluate_plan` with the scenario's jammer: the exact rate of both flights and powers."""
    from .jamming import JammingProblem
    from .problem import LENGTH_UNIT_M

    if "jammer_trajectory_m" not in record:
        raise ScenarioError("PLAN", "the scenario has a [jammer] but the plan has no jammer_trajectory_m/jammer_power_w; "
                                    "give the plan of `uav-secrecy mobile` with the jammer, or score it with --no-jammer")
    if mode is not None:
        mode, source = check_choice("mode", mode, EAVESDROPPER_MODES), mode_source
    elif "eavesdropper_mode" in record:
        mode, source = record["eavesdropper_mode"], "plan"
    else:
        mode, source = scenario.nodes.eavesdropper_mode, "scenario"
    samples = check_integer("samples", samples, minimum=1)
    seed = check_integer("seed", seed, minimum=0)
    violations = _violations(scenario, record)
    traj, power = record["trajectory_m"], record["power_w"]
    if traj.shape[0] != scenario.mission.num_slots:
        raise ScenarioError("PLAN", f"the plan has {traj.shape[0]} slots, the mission {scenario.mission.num_slots}; "
                                    "give a plan of this scenario")
    jp = JammingProblem.from_scenario(scenario.with_mode(mode), mode=mode)
    L = LENGTH_UNIT_M
    rate = float(np.mean(jp.slot_rates(traj / L, power, record["jammer_trajectory_m"] / L, record["jammer_power_w"])))
    stats = {"samples": samples, "mean": rate, "p5": rate, "min": rate, "below_worst_case": 0.0, "seed": seed}
    msg = (f"{rate:.4f} bps/Hz with the jammer (known node positions: worst case, nominal and every draw coincide)")
    if violations:
        msg += f"; the plan violates the scenario ({', '.join(v['constraint'] for v in violations)})"
    channel = channel_fields(scenario)
    designed = _channel_text(record["channel"]) if record.get("channel") else None
    designed = designed if designed not in (None, _channel_text(channel)) else None
    return PlanEvaluation(rate, rate, stats, mode, scenario.nodes.eavesdropper_uncertainty_m.tolist(),
                          scenario.nodes.receiver_uncertainty_m.tolist(), int(traj.shape[0]), 0, msg, source,
                          violations, **channel, designed_channel=designed, scenario=scenario)
