"""Command-line interface ``uav-secrecy`` -- a thin layer over the library API.

Every command accepts a scenario file or a preset name (``paper``). Bad input prints one line
``error: <key>: <problem>; <fix>`` on stderr and exits with status 2 (no traceback).
"""

from __future__ import annotations

import json
import math
import os
import pkgutil
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import click

# Only the standard library, click and the two vocabulary modules at start-up: `uav-secrecy --help` must not
# pay for NumPy, numba or SciPy. Every command imports the library modules it runs (heavy dependencies).
from .interrupts import catch_interrupts
from .validation import ScenarioError
from .vocabulary import DEFAULT_2D_ALTITUDE_M, DEFAULT_INIT, DEFAULT_METHOD, EAVESDROPPER_MODES, INIT_CHOICES, \
    JAMMER_SCHEMES, METHODS, PRESETS, SCHEMES, TRAJECTORY_SCHEMES

EXIT_BAD_INPUT = 2
MODES = EAVESDROPPER_MODES
INITS = INIT_CHOICES
SCENARIO_HELP = f"Scenario TOML file or preset name ({', '.join(PRESETS)})."


def load_scenario(path_or_preset: str):
    """:func:`uav_secrecy.scenario.load_scenario`, imported when a command runs (it needs NumPy)."""
    from .scenario import load_scenario as _load

    return _load(path_or_preset)


#: the channel models, read off the file names of ``uav_secrecy.channels`` (each model lives in the module named
#: after it; importing the package would load NumPy): ``--channel``'s choices
CHANNEL_MODELS = tuple(sorted(info.name.replace("_", "-") for info in pkgutil.iter_modules(
    [str(Path(__file__).resolve().parent / "channels")]) if not info.name.startswith("_")
    and info.name not in ("base", "compiled")))


def _channel_options(command):
    """``--channel MODEL`` / ``--environment NAME``: override ``channel.model`` / ``channel.environment``."""
    command = click.option("--environment", default=None, metavar="NAME",
                           help="Override channel.environment (probabilistic-los: suburban, urban, dense-urban, "
                                "highrise-urban).")(command)
    return click.option("--channel", type=click.Choice(CHANNEL_MODELS), default=None,
                        help="Override channel.model (the gain law; see `uav-secrecy show`).")(command)


def _uncertainty_options(command):
    """``--eavesdropper-uncertainty R`` / ``--receiver-uncertainty R``: one radius (m) for every node of that kind."""
    command = click.option("--receiver-uncertainty", "receiver_radius", type=float, default=None, metavar="R",
                           help="Radius (m) of every receiver's location-uncertainty disk; overrides "
                                "nodes.receiver_uncertainty_m (the design is then the worst case).")(command)
    return click.option("--eavesdropper-uncertainty", "eavesdropper_radius", type=float, default=None, metavar="R",
                        help="Radius (m) of every eavesdropper's location-uncertainty disk; overrides "
                             "nodes.eavesdropper_uncertainty_m (the design is then the worst case).")(command)


@contextmanager
def _named_options(keys: dict[str, str]):
    """A ScenarioError about one of ``keys`` (the library's name of an option's value, e.g. ``fixed_altitude_m``)
    names the option the user typed instead (``--altitude-m``)."""
    try:
        yield
    except ScenarioError as exc:
        key = (exc.key or "").split("[", 1)[0]
        if key not in keys:
            raise
        text = str(exc)
        raise ScenarioError(keys[key], text[len(exc.key) + 2:] if text.startswith(f"{exc.key}: ") else text) from None


#: scenario key -> the command-line option that overrides it (errors name the option the user typed)
_OVERRIDE_FLAGS = {"nodes.eavesdropper_uncertainty_m": "--eavesdropper-uncertainty",
                   "nodes.receiver_uncertainty_m": "--receiver-uncertainty",
                   "channel.model": "--channel", "channel.environment": "--environment",
                   "mission.energy_budget_j": "--energy-budget"}


def _load_with_overrides(scenario: str, *, eavesdropper_radius: float | None = None,
                         receiver_radius: float | None = None, channel: str | None = None,
                         environment: str | None = None, energy_budget: float | None = None):
    """The scenario with the command line's overrides applied (validated like the TOML keys): the uncertainty
    radii and the channel model. ``--environment`` alone selects the probabilistic-LoS model when the scenario's
    model has no environment."""
    sc = load_scenario(scenario)
    if environment is not None and channel is None:
        from .channels import MODELS, model_class

        if "environment" not in model_class(sc.channel.model).config_keys:
            channel = next(m.name for m in MODELS if "environment" in m.config_keys)
    overrides = {key: value for key, value in (("nodes.eavesdropper_uncertainty_m", eavesdropper_radius),
                                               ("nodes.receiver_uncertainty_m", receiver_radius),
                                               ("channel.model", channel), ("channel.environment", environment),
                                               ("mission.energy_budget_j", energy_budget))
                 if value is not None}
    if not overrides:
        return sc
    with _named_options(_OVERRIDE_FLAGS):
        return sc.with_overrides(overrides)


def _gap_text(gap: float) -> str:
    """``"within 0.86 % of the best possible"`` (a relative certified gap, in the user's words)."""
    return f"within {100 * gap:.2f} % of the best possible"


def _atomic_write(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically with the umask's permissions (:mod:`uav_secrecy.fileio`)."""
    from .fileio import atomic_write_text

    _check_out_dir(path)
    atomic_write_text(path, text)


def _check_out_dir(path: Path) -> None:
    parent = Path(path).parent if str(Path(path).parent) else Path(".")
    if not parent.is_dir():
        raise ScenarioError("--out", f"directory '{parent}' does not exist; create it first or choose another path")


def _echo_json(obj: dict) -> None:
    click.echo(json.dumps(obj, indent=2, allow_nan=False))


def _fmt_pos(pos) -> str:
    return "(" + ", ".join(f"{v:.2f}" for v in pos) + ") m"


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="uav-secrecy")
def app() -> None:
    """Secure UAV flight design with CoMP reception (Yao & Xu): placement, trajectory and power."""


# --------------------------------------------------------------------------- #
@app.command()
@click.argument("scenario")
def show(scenario: str) -> None:
    """Validate SCENARIO and print it as TOML (start your own with `show paper > my.toml`)."""
    sc = load_scenario(scenario)
    ch = sc.channel
    click.echo(sc.to_toml(comments=True), nl=False)
    click.echo(
        f"# link budget: SNR at 1 m = P_dBm {ch.reference_gain_db:+g} dB - ({ch.noise_power_dbm:g} dBm) "
        f"= {sc.uav.max_power_dbm + ch.reference_gain_db - ch.noise_power_dbm:g} dB at P = {sc.uav.max_power_dbm:g} dBm"
    )
    desc = ch.gain_model().describe()
    click.echo(f"# channel model: {desc.pop('channel_model')} ("
               + ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}" for k, v in desc.items()) + ")")


@app.command()
@click.argument("scenario")
@click.option("--eavesdroppers", type=click.Choice(MODES), default=None, help="Override nodes.eavesdropper_mode.")
@click.option("--power-dbm", type=float, default=None, help="Override uav.max_power_dbm (P, dBm).")
@click.option("--gap", "gap", type=click.FloatRange(1e-5, 1.0), default=None, metavar="BPS",
              help="Refine the certified search until the optimum is certified within BPS bps/Hz [default: about "
                   "0.01 bps/Hz; each halving costs about four times the time].")
@_uncertainty_options
@_channel_options
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object instead of a summary.")
def static(scenario: str, eavesdroppers: str | None, power_dbm: float | None, gap: float | None,
           eavesdropper_radius: float | None, receiver_radius: float | None, channel: str | None,
           environment: str | None, as_json: bool) -> None:
    """Optimal quasi-stationary 3D placement and power (P1-I / P1-II) and the SNR benchmark."""
    sc = _load_with_overrides(scenario, eavesdropper_radius=eavesdropper_radius, receiver_radius=receiver_radius,
                              channel=channel, environment=environment)
    from .static import solve_static

    with _named_options({"power_dbm": "--power-dbm", "gap_bps_hz": "--gap"}):
        result = solve_static(sc, mode=eavesdroppers, power_dbm=power_dbm, gap_bps_hz=gap)
    if as_json:
        _echo_json(result.to_dict())
        return
    gain = result.secrecy_rate_bps_hz - result.benchmark_secrecy_rate_bps_hz
    click.echo(f"Quasi-stationary UAV, scenario '{sc.name}', {result.eavesdropper_mode} eavesdroppers, "
               f"P = {result.max_power_w:.4g} W")
    click.echo(f"  optimal secrecy rate   {result.secrecy_rate_bps_hz:.4f} bps/Hz at {_fmt_pos(result.position_m)}, "
               f"p = {result.power_w:.4g} W" + (" (worst case over the uncertainty disks)"
                                                 if result.nominal_secrecy_rate_bps_hz is not None else ""))
    if result.nominal_secrecy_rate_bps_hz is not None:
        click.echo(f"  at the estimates       {result.nominal_secrecy_rate_bps_hz:.4f} bps/Hz (nominal node positions)")
    click.echo(f"  SNR-max benchmark      {result.benchmark_secrecy_rate_bps_hz:.4f} bps/Hz at "
               f"{_fmt_pos(result.benchmark_position_m)}")
    click.echo(f"  gain over benchmark    {gain:+.4f} bps/Hz")
    cert = result.optimality_gap_bps_hz
    if result.status == 1:
        click.echo("  optimality             no location has a positive secrecy rate: the best is not to transmit")
    elif cert < 5e-5:  # below half a unit of the printed 4th decimal
        click.echo(f"  optimality             certified optimal to the printed decimals (within {cert:.1g} bps/Hz)")
    else:
        shown = f"{cert:.3f}" if cert >= 5e-4 else f"{cert:.1g}"
        click.echo(f"  optimality             certified within {shown} bps/Hz "
                   f"({100 * cert / result.secrecy_rate_bps_hz:.2f} %) of the best possible placement (--gap BPS "
                   "tightens it)")
    click.echo(f"  time                   {result.wall_time_s:.2f} s")


@app.command()
@click.argument("scenario")
@click.option("--scheme", type=click.Choice(SCHEMES + JAMMER_SCHEMES[1:]), default="proposed", show_default=True,
              help="Trajectory/power scheme (with a [jammer]: proposed, jammer-hover or jammer-straight).")
@click.option("--eavesdroppers", type=click.Choice(MODES), default=None, help="Override nodes.eavesdropper_mode.")
@click.option("--duration", type=float, default=None, help="Override mission.duration_s (T, s).")
@click.option("--method", type=click.Choice(METHODS), default=DEFAULT_METHOD, show_default=True,
              help="Trajectory back end: fast (banded interior point) or reference (paper's CVXPY model).")
@click.option("--altitude-m", type=float, default=DEFAULT_2D_ALTITUDE_M, show_default=True,
              help="Fixed altitude of the 2d scheme (m).")
@click.option("--init", type=click.Choice(INITS), default=DEFAULT_INIT, show_default=True,
              help="Initial trajectory: multistart (fly-hover-fly and fly-hover-fly to each peak of the "
                   "quasi-stationary rate map, best kept), fhf (the paper's start), global (DP search), best "
                   "(the better of fhf and global).")
@click.option("--bound/--no-bound", default=True, show_default=True,
              help="Certify the plan with an upper bound and report the gap.")
@click.option("--bound-time", type=click.FloatRange(0.1, 3600), default=30.0, show_default=True,
              help="Time limit of the bound computation (s), from after the kernels are compiled; the bound then "
                   "depends on the machine's load.")
@click.option("--work-limit", type=click.FloatRange(1e3, 1e15), default=None,
              help="Deterministic budget of the bound in cell operations (about 2.5e8 per second on 2 cores) instead "
                   "of --bound-time: the same input gives the same bound on any machine.")
@_uncertainty_options
@_channel_options
@click.option("--energy-budget", type=float, default=None, metavar="J",
              help="Override mission.energy_budget_j: the propulsion energy (J) the flight may use (the default "
                   "rotary-wing model of [uav.propulsion] when the scenario has none).")
@click.option("--min-energy", is_flag=True,
              help="Print the least propulsion energy that flies the mission in T (for the scheme) and exit.")
@click.option("--no-jammer", is_flag=True, help="Solve without the scenario's [jammer] (for comparison).")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object instead of a summary.")
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Also write the JSON result to this file (atomically).")
def mobile(scenario: str, scheme: str, eavesdroppers: str | None, duration: float | None, method: str,
           altitude_m: float, init: str, bound: bool, bound_time: float, work_limit: float | None,
           eavesdropper_radius: float | None, receiver_radius: float | None, channel: str | None,
           environment: str | None, energy_budget: float | None, min_energy: bool, no_jammer: bool, as_json: bool,
           out: Path | None) -> None:
    """Joint 3D trajectory and power allocation (P2-I / P2-II) for one scheme."""
    sc = _load_with_overrides(scenario, eavesdropper_radius=eavesdropper_radius, receiver_radius=receiver_radius,
                              channel=channel, environment=environment, energy_budget=energy_budget)
    if out is not None:
        _check_out_dir(out)
    if min_energy:
        _print_min_energy(sc, scheme, duration, altitude_m, as_json)
        return
    import numpy as np

    from .mobile import solve_mobile

    jamming = sc.jammer is not None and not no_jammer
    if not jamming and scheme in JAMMER_SCHEMES[1:]:
        raise ScenarioError("scheme", f"{scheme!r} needs a jammer; add a [jammer] table to the scenario (e.g. the "
                                      "preset paper-jammer)" + (" or drop --no-jammer" if no_jammer else ""))
    with _named_options({"fixed_altitude_m": "--altitude-m"}), \
            _certificate_bar(bound and not as_json and not jamming) as bar:
        result = solve_mobile(sc, scheme=scheme, mode=eavesdroppers, duration_s=duration, method=method,
                              fixed_altitude_m=altitude_m, init=init, bound=bound and not jamming,
                              bound_time_limit_s=bound_time, bound_work_limit=work_limit, bound_progress=bar,
                              use_jammer=not no_jammer)
    payload = result.to_dict()
    if out is not None:
        _atomic_write(out, json.dumps(payload, indent=2, allow_nan=False) + "\n")
    if as_json:
        _echo_json(payload)
        return
    optimised = result.scheme in TRAJECTORY_SCHEMES
    click.echo(f"Mobile UAV, scenario '{sc.name}', scheme {result.scheme}, {result.eavesdropper_mode} eavesdroppers, "
               f"T = {result.duration_s:g} s ({result.slots} slots)" + (f", method {result.method}" if optimised else ""))
    click.echo(f"  average secrecy rate   {result.average_secrecy_rate_bps_hz:.4f} bps/Hz" +
               (" (worst case per slot over the uncertainty disks)"
                if result.nominal_average_secrecy_rate_bps_hz is not None else ""))
    if result.nominal_average_secrecy_rate_bps_hz is not None:
        click.echo(f"  at the estimates       {result.nominal_average_secrecy_rate_bps_hz:.4f} bps/Hz "
                   "(nominal node positions)")
    if result.upper_bound_bps_hz is not None:
        click.echo(f"  optimality             certified {_gap_text(result.gap)} (upper bound "
                   f"{result.upper_bound_bps_hz:.4f} bps/Hz)")
    if result.jammer_power_w is not None:
        pj = result.jammer_power_w
        click.echo(f"  without the jammer     {result.no_jammer_average_secrecy_rate_bps_hz:.4f} bps/Hz (the proposed "
                   f"design, same scenario); receivers {'cancel' if result.receivers_cancel_jamming else 'suffer'} the "
                   "jamming")
        click.echo(f"  jammer                 power mean {pj.mean():.4g} W, peak {pj.max():.4g} W; closest approach "
                   f"{np.min(np.linalg.norm(result.trajectory_m - result.jammer_trajectory_m, axis=1)):.1f} m "
                   f"(separation >= {result.min_separation_m:g} m)")
        if bound:
            click.echo("  optimality             no certificate: the jamming problem has no certified upper bound yet "
                       "(--no-jammer certifies the plan without the jammer)")
    p = result.power_w
    click.echo(f"  power                  mean {p.mean():.4g} W, peak {p.max():.4g} W, "
               f"{int((p <= 1e-12).sum())} silent slots")
    z = result.trajectory_m[:, 2]
    click.echo(f"  altitude               {z.min():.1f} .. {z.max():.1f} m")
    if result.propulsion_energy_j is not None:
        click.echo(f"  propulsion energy      {result.propulsion_energy_j:.1f} J" +
                   (f" (budget {result.energy_budget_j:g} J)" if result.energy_budget_j is not None else ""))
    click.echo(f"  optimisation           {_optimisation_text(result)}")
    click.echo(f"  time                   solve {result.solve_time_s:.2f} s" +
               (f"; certificate {result.bound_time_s:.2f} s (budget: {result.bound_budget}"
                f"{'' if result.bound_budget.startswith('work') else ', load-dependent'})"
                if result.bound_time_s is not None else ""))
    if out is not None:
        click.echo(f"  written                {out}")


def _print_min_energy(sc, scheme: str, duration: float | None, altitude_m: float, as_json: bool) -> None:
    """``mobile --min-energy``: the least propulsion energy of the flight (:func:`uav_secrecy.initial.least_energy_j`)."""
    from .initial import check_feasibility, least_energy_j

    if sc.mission is None:
        raise ScenarioError("mission", "the scenario has no [mission] table; add one to plan a mobile flight")
    if duration is not None:
        sc = sc.with_overrides({"mission.duration_s": duration})
    fixed = altitude_m if scheme == "2d" else None
    check_feasibility(sc.with_overrides({"mission.energy_budget_j": 1e300}), fixed_altitude_m=fixed)
    least = least_energy_j(sc, fixed_altitude_m=fixed)
    if as_json:
        _echo_json({"least_energy_j": least, "duration_s": sc.mission.duration_s, "scheme": scheme})
        return
    click.echo(f"least propulsion energy of the flight in {sc.mission.duration_s:g} s (scheme {scheme}): "
               f"{math.ceil(least * 100.0) / 100.0:.2f} J")


@app.command()
@click.argument("scenario")
@click.option("--scheme", type=click.Choice(SCHEMES), default="proposed", show_default=True,
              help="Bound the problem of this scheme (2d: fixed altitude; fhf schemes use the 3D bound).")
@click.option("--eavesdroppers", type=click.Choice(MODES), default=None, help="Override nodes.eavesdropper_mode.")
@click.option("--duration", type=float, default=None, help="Override mission.duration_s (T, s).")
@click.option("--altitude-m", type=float, default=DEFAULT_2D_ALTITUDE_M, show_default=True,
              help="Fixed altitude of the 2d scheme (m).")
@click.option("--tolerance", type=click.FloatRange(1e-4, 1.0), default=0.01, show_default=True,
              help="Stop refining once the relative gap to the best plan found is below this.")
@click.option("--time-limit", type=click.FloatRange(0.1, 3600), default=30.0, show_default=True,
              help="Time limit (s), from after the kernels are compiled; the bound then depends on the machine's "
                   "load.")
@click.option("--work-limit", type=click.FloatRange(1e3, 1e15), default=None,
              help="Deterministic budget in cell operations (about 2.5e8 per second on 2 cores) instead of --time-limit: "
                   "the same input gives the same bound on any machine.")
@_uncertainty_options
@_channel_options
@click.option("--no-jammer", is_flag=True, help="Bound the problem without the scenario's [jammer].")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object instead of a summary.")
def bound(scenario: str, scheme: str, eavesdroppers: str | None, duration: float | None, altitude_m: float,
          tolerance: float, time_limit: float, work_limit: float | None, eavesdropper_radius: float | None,
          receiver_radius: float | None, channel: str | None, environment: str | None, no_jammer: bool,
          as_json: bool) -> None:
    """Certified upper bound on the average secrecy rate of the mobile problem (and the best plan found)."""
    sc = _load_with_overrides(scenario, eavesdropper_radius=eavesdropper_radius, receiver_radius=receiver_radius,
                              channel=channel, environment=environment)
    if sc.jammer is not None:
        if not no_jammer:
            raise ScenarioError("jammer", "the jamming problem has no certificate yet (the bound covers one UAV); "
                                          "--no-jammer certifies the problem without the jammer")
        sc = sc.without_jammer()
    from .bounds import upper_bound
    from .mobile import ao_polisher

    with _named_options({"fixed_altitude_m": "--altitude-m"}), _certificate_bar(not as_json) as bar:
        result = upper_bound(sc, mode=eavesdroppers, duration_s=duration, scheme=scheme, fixed_altitude_m=altitude_m,
                             tolerance=tolerance, time_limit_s=time_limit, work_limit=work_limit,
                             polish=ao_polisher(sc, scheme, altitude_m, duration), progress=bar)
    budget = (f"work limit {work_limit:.3g} cell operations" if work_limit is not None
              else f"time limit {time_limit:g} s, load-dependent")
    if as_json:
        _echo_json({**result.to_dict(), "budget": budget})
        return
    click.echo(f"Certified upper bound, scenario '{sc.name}', scheme {result.scheme}, {result.eavesdropper_mode} "
               f"eavesdroppers, T = {result.duration_s:g} s ({result.slots} slots)")
    click.echo(f"  upper bound            {result.upper_bound_bps_hz:.4f} bps/Hz: no feasible plan does better")
    click.echo(f"  best plan found        {result.plan_rate_bps_hz:.4f} bps/Hz, certified {_gap_text(result.gap)}")
    click.echo(f"  tolerance              {100 * result.tolerance:g} %: " +
               ("reached" if result.success else
                f"not reached, the budget ran out first at a certified gap of {100 * result.gap:.2f} % "
                "(raise --time-limit or --work-limit)"))
    click.echo(f"  time                   {result.wall_time_s:.1f} s (budget: {budget})")


@app.command()
@click.argument("scenario")
@click.argument("plan", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--samples", type=click.IntRange(1, 10_000_000), default=1000, show_default=True,
              help="Monte Carlo draws of the node positions (uniform in the disks, fixed over the mission).")
@click.option("--seed", type=click.IntRange(0, 2**63 - 1), default=0, show_default=True, help="Random seed.")
@click.option("--eavesdroppers", type=click.Choice(MODES), default=None, help="Override nodes.eavesdropper_mode.")
@_uncertainty_options
@_channel_options
@click.option("--no-jammer", is_flag=True, help="Score the plan without the scenario's [jammer].")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object instead of a summary.")
def evaluate(scenario: str, plan: Path, samples: int, seed: int, eavesdroppers: str | None,
             eavesdropper_radius: float | None, receiver_radius: float | None, channel: str | None,
             environment: str | None, no_jammer: bool, as_json: bool) -> None:
    """Score PLAN (the JSON of `mobile --json` or `--out`) against SCENARIO with location uncertainty: exact
    worst case, nominal rate and a Monte Carlo over sampled node positions."""
    sc = _load_with_overrides(scenario, eavesdropper_radius=eavesdropper_radius, receiver_radius=receiver_radius,
                              channel=channel, environment=environment)
    from .evaluation import evaluate_plan

    result = evaluate_plan(sc, plan, samples=samples, seed=seed, mode=eavesdroppers, mode_source="--eavesdroppers",
                           use_jammer=not no_jammer)
    if result.violations:  # still scored, but never silently
        click.echo("warning: the plan violates the scenario (" + "; ".join(v["message"] for v in result.violations)
                   + "); scored anyway", err=True)
    if result.designed_channel is not None:
        click.echo(f"warning: the plan was designed under the {result.designed_channel} channel; scored under the "
                   f"scenario's ({result.channel_model}{f', {result.environment}' if result.environment else ''}); "
                   "give --channel/--environment to score it under another", err=True)
    if as_json:
        _echo_json(result.to_dict())
        return
    mc = result.monte_carlo
    source = {"plan": "the plan's mode", "scenario": "the scenario's mode"}.get(result.mode_source, result.mode_source)
    if sc.jammer is not None and not no_jammer:
        click.echo(f"Plan {plan} ({result.slots} slots) against scenario '{sc.name}' with its jammer, "
                   f"{result.eavesdropper_mode} eavesdroppers ({source})")
        click.echo(f"  average secrecy rate   {result.nominal_average_secrecy_rate_bps_hz:.4f} bps/Hz (both flights and "
                   "powers; node positions known)")
        return
    click.echo(f"Plan {plan} ({result.slots} slots) against scenario '{sc.name}', {result.eavesdropper_mode} "
               f"eavesdroppers ({source}), radii: eavesdroppers {result.eavesdropper_uncertainty_m} m, receivers "
               f"{result.receiver_uncertainty_m} m")
    click.echo(f"  worst case (exact)     {result.worst_case_average_secrecy_rate_bps_hz:.4f} bps/Hz "
               "(every node at its worst point in every slot)")
    click.echo(f"  nominal                {result.nominal_average_secrecy_rate_bps_hz:.4f} bps/Hz (estimated positions)")
    click.echo(f"  Monte Carlo ({mc['samples']} draws, seed {mc['seed']}, nodes fixed over the mission): mean "
               f"{mc['mean']:.4f}, 5th percentile {mc['p5']:.4f}, min {mc['min']:.4f}; "
               f"{100 * mc['below_worst_case']:.2f} % below the worst case")


@app.command()
@click.option("--preset", type=click.Choice(("paper", "paper-50db", "both")), default=None,
              help="Reading(s) of the paper's link budget to reproduce, each into OUT/<name>/ with a side-by-side "
                   "claims table in OUT/report.md  [default: both]")
@click.option("--scenario", "scenario", default=None,
              help="A custom scenario (TOML file or preset name) instead: one reading, written into OUT.")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=Path("reproduction"),
              show_default=True, help="Output directory (figures, CSV, report.md/html, cache/).")
@click.option("--quick", is_flag=True,
              help="Coarse smoke run (fewer points, coarser grids, no certified bounds).")
@click.option("--jobs", type=click.IntRange(1, 256), default=None, help="Worker processes [default: all cores].")
@click.option("--method", type=click.Choice(METHODS), default=None,
              help="Trajectory back end: fast (banded interior point) or reference (paper's CVXPY model) "
                   "[default: fast when available].")
@click.option("--no-cache", is_flag=True, help="Recompute every case (ignore OUT/cache; the fresh results replace it).")
@click.option("--figures-dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Also copy the PNG figures here (e.g. docs/figures for the README); readings other than "
                   "'paper' go to a subfolder named after them.")
@click.option("--json", "as_json", is_flag=True, help="Print a JSON summary instead of text.")
def reproduce(preset: str | None, scenario: str | None, out: Path, quick: bool, jobs: int | None,
              method: str | None, no_cache: bool, figures_dir: Path | None, as_json: bool) -> None:
    """Reproduce every figure of the paper (Figs 2-10): PNG/PDF/CSV each, report.md/html with every claim checked."""
    import shutil

    from .experiments import reproduce as run_reproduction
    from .experiments import reproduce_readings
    from .experiments.cases import CasesInterrupted
    from .experiments.reproduce import claims_holding

    if preset is not None and scenario is not None:
        raise ScenarioError("--preset", "cannot be combined with --scenario; give one of them")
    for flag, path in (("--out", out), ("--figures-dir", figures_dir)):
        if path is not None and path.exists() and not path.is_dir():
            raise ScenarioError(flag, f"'{path}' is a file; give a directory (it is created if missing)")
    sc = load_scenario(scenario) if scenario is not None else None
    names = ("paper", "paper-50db") if preset in (None, "both") else (preset,)
    jobs = jobs or os.cpu_count() or 1
    try:
        with _progress_bar("reproducing", enabled=not as_json) as bar:
            current = ["cases"]

            def advance(done: int, total: int, label: str, *, phase: str = "cases", work=None) -> None:
                if phase != current[0]:  # the cases are done: the figures, the extension section, the reports
                    current[0] = phase
                    bar.start_phase("drawing figures and reports", unit="steps")
                bar(done, total, label, work=work)

            if sc is not None:
                single = run_reproduction(sc, out, quick=quick, jobs=jobs, method=method, use_cache=not no_cache,
                                          progress=advance)
                readings, comparison = {single.name: single}, None
            else:
                comparison = reproduce_readings({n: n for n in names}, out, quick=quick, jobs=jobs, method=method,
                                                use_cache=not no_cache, progress=advance)
                readings = comparison.readings
    except CasesInterrupted as exc:
        where = {"figures": " while drawing the figures", "report": " while writing the reports"}.get(exc.phase, "")
        redraw = " (the figures and reports are drawn again from the cache)" if exc.phase != "cases" else ""
        click.echo(f"interrupted{where}: {exc.cached} of {exc.total} cases are cached in {exc.directory}; "
                   f"rerun the same command to resume{redraw}", err=True)
        raise click.Abort() from None  # the CLI prints "error: interrupted" and exits 130
    if figures_dir is not None:
        for name, rep in readings.items():
            target = figures_dir if (sc is not None or name == "paper") else figures_dir / name
            target.mkdir(parents=True, exist_ok=True)
            for fig in rep.figures + [f for sec in (rep.extension, rep.channels, rep.energy, rep.jamming)
                                      if sec is not None
                                      for f in sec.figures]:
                shutil.copyfile(rep.out_dir / f"{fig.name}.png", target / f"{fig.name}.png")
    first = next(iter(readings.values()))
    top = comparison if comparison is not None else first
    summary = {
        "out_dir": str(out), "quick": quick, "method": first.plan.method, "jobs": jobs,
        "wall_time_s": top.wall_time_s, "cases": top.cases_total, "cases_cached": top.cases_cached,
        "compute_time_s": top.compute_time_s,
        "readings": {name: rep.summary() for name, rep in readings.items()},
        "conclusion": comparison.conclusion if comparison is not None else None,
        "all_passed": all(rep.all_passed for rep in readings.values()),
    }
    if sc is not None:  # one reading: its checks at the top level, as before
        summary.update(checks=[c.to_dict() | {"detail": c.detail} for c in first.checks], files=first.files)
    if as_json:
        _echo_json(summary)
        return
    click.echo(f"Reproduced {len(readings)} reading(s) ({', '.join(readings)}) into {out}/ in {top.wall_time_s:.1f} s: "
               f"{top.cases_total} cases, {top.cases_cached} from cache, compute time of the cases "
               f"{top.compute_time_s:.1f} s (method {first.plan.method})")
    width = max(len(n) for n in readings)
    click.echo("  " + "  ".join(n.ljust(max(width, 4)) for n in readings) + "  claim")
    for i, c in enumerate(first.checks):
        marks = "  ".join(rep.checks[i].verdict.ljust(max(width, 4)) for rep in readings.values())
        click.echo(f"  {marks}  {c.id} {c.figure}: {c.claim[:90]}{'...' if len(c.claim) > 90 else ''}")
    click.echo("  claims holding: " + ", ".join(f"{n} {claims_holding(r.checks)}" for n, r in readings.items())
               + f" (why each FAIL fails: {out / 'report.md'})")
    if comparison is not None and len(readings) > 1:
        click.echo("  " + comparison.conclusion.split("Conclusion: ", 1)[-1])
    for name, rep in readings.items():
        for label, section in (("robust design", rep.extension), ("probabilistic LoS", rep.channels),
                               ("energy budget", rep.energy), ("cooperative jamming", rep.jamming)):
            if section is not None:
                ext = section.checks
                click.echo(f"  extension beyond the paper ({label}, {name}): {sum(c.passed for c in ext)}/{len(ext)} "
                           "checks PASS" + "".join(f"; FAIL {c.id}: {c.measured}" for c in ext if not c.passed))
    click.echo(f"  report: {out / 'report.md'}, {out / 'report.html'}")


@contextmanager
def _certificate_bar(enabled: bool):
    """On a terminal, a progress bar for the certificate (the share of its budget used, the certified gap so far):
    ``with _certificate_bar(on) as bar: upper_bound(..., progress=bar)``. Elsewhere (a pipe, a log) ``bar`` is
    None and nothing is printed: the command's output is its summary."""
    from rich.console import Console

    if not (enabled and Console(stderr=True).is_terminal):
        yield None
        return
    from .progress import ProgressReporter

    with ProgressReporter("certifying: % of the budget", unit="%", terminal=True, rate=False) as bar:
        yield lambda share, state: bar(round(100 * share), 100, state)


def _optimisation_text(result) -> str:
    """How the plan came about, in a user's words (the solver's one-line ``message`` is in --json)."""
    if result.jammer_power_w is not None:
        moves = {"proposed": "both flights and both powers", "jammer-straight": "the transmitter and the jamming power",
                 "jammer-hover": "the transmitter (the jammer's path and power fixed)"}[result.scheme]
        state = "converged" if result.converged else "stopped at the iteration limit"
        return (f"{state} after {result.iterations} AO iterations over {moves}, from the plan without the jammer"
                if result.status in (0, 1) else result.message)
    if result.scheme not in TRAJECTORY_SCHEMES:
        power = "adaptive" if result.scheme == "fhf-adaptive" else "constant"
        return f"fly-hover-fly path (Remark 1) with {power} power: no trajectory to optimise"
    start = {"fhf": "the paper's fly-hover-fly start", "multistart": "a fly-hover-fly start to a peak of the rate map",
             "global": "the global (DP) start"}.get(result.init, "the given start")
    ended = {0: f"converged after {result.iterations} AO iterations",
             1: f"stopped at the iteration limit ({result.iterations} AO iterations)",
             2: "stopped early: an SCA step lowered the objective (solver inaccuracy)",
             3: "stopped early: the convex solver failed",
             4: "stopped early: an SCA step broke a constraint"}.get(result.status, result.message)
    return f"{ended} from {start}" + ("" if result.status in (0, 1) else "; the plan is the last feasible iterate")


class _progress_bar:
    """``with _progress_bar(description, enabled) as advance: advance(done, total, label)`` -- the shared
    :class:`~uav_secrecy.progress.ProgressReporter`: a rich bar on a terminal, plain lines on stderr
    every few seconds otherwise (CI, nohup, log files), nothing when disabled (``--json``)."""

    def __new__(cls, description: str, enabled: bool = True):
        from .progress import ProgressReporter

        return ProgressReporter(description, enabled=enabled)


def _register_study_commands() -> None:
    from .studies.cli import export, plot_study, sweep

    for command in (sweep, export, plot_study):
        app.add_command(command)


_register_study_commands()


def _register_explore_command() -> None:
    from .explore.cli import explore

    app.add_command(explore)


_register_explore_command()


# --------------------------------------------------------------------------- #
def main(argv: list[str] | None = None) -> int:
    """Console-script entry point. Returns (and exits with) the status code."""
    command = app
    args = sys.argv[1:] if argv is None else argv
    try:
        with catch_interrupts():  # a Ctrl-C is never swallowed (uav_secrecy.interrupts)
            # without standalone mode, click returns the code of a click.exceptions.Exit instead of raising it
            code = command.main(args=args, prog_name="uav-secrecy", standalone_mode=False)
    except ScenarioError as exc:
        click.echo(f"error: {exc}", err=True)
        return _exit(EXIT_BAD_INPUT, argv)
    except click.exceptions.NoArgsIsHelpError as exc:
        click.echo(exc.ctx.get_help() if exc.ctx else str(exc))
        return _exit(EXIT_BAD_INPUT, argv)
    except click.UsageError as exc:
        hint = f" (see 'uav-secrecy {exc.ctx.info_name} --help')" if exc.ctx and exc.ctx.info_name != "uav-secrecy" else \
            " (see 'uav-secrecy --help')"
        click.echo(f"error: {' '.join(exc.format_message().split())}{hint}", err=True)
        return _exit(EXIT_BAD_INPUT, argv)
    except click.exceptions.Exit as exc:
        return _exit(exc.exit_code, argv)
    except click.Abort:
        click.echo("error: interrupted", err=True)
        return _exit(130, argv)
    except KeyboardInterrupt:
        click.echo("error: interrupted", err=True)
        return _exit(130, argv)
    except BrokenPipeError:  # e.g. `uav-secrecy ... | head`
        return _exit(0, argv)
    except Exception as exc:  # an internal fault: one line, traceback only on request
        if os.environ.get("UAV_SECRECY_DEBUG"):
            raise
        click.echo(f"error: internal error {type(exc).__name__}: {' '.join(str(exc).split())[:300]} "
                   "(set UAV_SECRECY_DEBUG=1 for the traceback and please report it)", err=True)
        return _exit(1, argv)
    return _exit(code if isinstance(code, int) else 0, argv)


def _exit(code: int, argv: list[str] | None) -> int:
    if argv is None:
        if code == 130:
            _leave_after_interrupt()
        sys.exit(code)
    return code


def _leave_after_interrupt(wait_s: float = 3.0) -> None:
    """After a Ctrl-C: give the worker pools' threads ``wait_s`` to end, then leave at once if one is still alive
    (the interpreter's exit would join it without a time limit: a pool whose killed workers left its queue's feeder
    blocked never ends)."""
    import threading

    deadline = time.monotonic() + wait_s
    others = [t for t in threading.enumerate() if t is not threading.current_thread() and not t.daemon]
    for thread in others:
        thread.join(max(0.0, deadline - time.monotonic()))
    if any(t.is_alive() for t in others):
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(130)


if __name__ == "__main__":  # pragma: no cover
    main()
