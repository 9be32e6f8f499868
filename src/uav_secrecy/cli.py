"""Command-line interface ``uav-secrecy`` -- a thin layer over the library API.

Every command accepts a scenario file or a preset name (``paper``). Bad input prints one line
``error: <key>: <problem>; <fix>`` on stderr and exits with status 2 (no traceback).
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
from pathlib import Path

import click

from .scenario import ScenarioError, load_scenario

EXIT_BAD_INPUT = 2
MODES = ("non-colluding", "colluding")
SCHEMES = ("proposed", "2d", "fhf-adaptive", "fhf-constant")
SCENARIO_HELP = "Scenario TOML file or preset name (paper)."


def _atomic_write(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` via a temporary file + rename: never a half-written file."""
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    if not directory.is_dir():
        raise ScenarioError("--out", f"directory '{directory}' does not exist; create it first or choose another path")
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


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
    click.echo(sc.to_toml(), nl=False)
    click.echo(
        f"# link budget: SNR at 1 m = P_dBm {ch.reference_gain_db:+g} dB - ({ch.noise_power_dbm:g} dBm) "
        f"= {sc.uav.max_power_dbm + ch.reference_gain_db - ch.noise_power_dbm:g} dB at P = {sc.uav.max_power_dbm:g} dBm"
    )


@app.command()
@click.argument("scenario")
@click.option("--eavesdroppers", type=click.Choice(MODES), default=None, help="Override nodes.eavesdropper_mode.")
@click.option("--power-dbm", type=float, default=None, help="Override uav.max_power_dbm (P, dBm).")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object instead of a summary.")
def static(scenario: str, eavesdroppers: str | None, power_dbm: float | None, as_json: bool) -> None:
    """Optimal quasi-stationary 3D placement and power (P1-I / P1-II) and the SNR benchmark."""
    sc = load_scenario(scenario)
    from .static import solve_static

    result = solve_static(sc, mode=eavesdroppers, power_dbm=power_dbm)
    if as_json:
        _echo_json(result.to_dict())
        return
    gain = result.secrecy_rate_bps_hz - result.benchmark_secrecy_rate_bps_hz
    click.echo(f"Quasi-stationary UAV, scenario '{sc.name}', {result.eavesdropper_mode} eavesdroppers, "
               f"P = {result.max_power_w:.4g} W")
    click.echo(f"  optimal secrecy rate   {result.secrecy_rate_bps_hz:.4f} bps/Hz at {_fmt_pos(result.position_m)}, "
               f"p = {result.power_w:.4g} W")
    click.echo(f"  SNR-max benchmark      {result.benchmark_secrecy_rate_bps_hz:.4f} bps/Hz at "
               f"{_fmt_pos(result.benchmark_position_m)}")
    click.echo(f"  gain over benchmark    {gain:+.4f} bps/Hz")
    click.echo(f"  status                 {result.message} ({result.wall_time_s:.2f} s)")


@app.command()
@click.argument("scenario")
@click.option("--scheme", type=click.Choice(SCHEMES), default="proposed", show_default=True,
              help="Trajectory/power scheme.")
@click.option("--eavesdroppers", type=click.Choice(MODES), default=None, help="Override nodes.eavesdropper_mode.")
@click.option("--duration", type=float, default=None, help="Override mission.duration_s (T, s).")
@click.option("--method", default="reference", show_default=True, help="Trajectory back end (reference = CVXPY).")
@click.option("--altitude-m", type=float, default=200.0, show_default=True, help="Fixed altitude of the 2d scheme (m).")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object instead of a summary.")
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Also write the JSON result to this file (atomically).")
def mobile(scenario: str, scheme: str, eavesdroppers: str | None, duration: float | None, method: str,
           altitude_m: float, as_json: bool, out: Path | None) -> None:
    """Joint 3D trajectory and power allocation (P2-I / P2-II) for one scheme."""
    sc = load_scenario(scenario)
    from .mobile import solve_mobile

    result = solve_mobile(sc, scheme=scheme, mode=eavesdroppers, duration_s=duration, method=method,
                          fixed_altitude_m=altitude_m)
    payload = result.to_dict()
    if out is not None:
        _atomic_write(out, json.dumps(payload, indent=2, allow_nan=False) + "\n")
    if as_json:
        _echo_json(payload)
        return
    click.echo(f"Mobile UAV, scenario '{sc.name}', scheme {result.scheme}, {result.eavesdropper_mode} eavesdroppers, "
               f"T = {result.duration_s:g} s ({result.slots} slots), method {result.method}")
    click.echo(f"  average secrecy rate   {result.average_secrecy_rate_bps_hz:.4f} bps/Hz")
    p = result.power_w
    click.echo(f"  power                  mean {p.mean():.4g} W, peak {p.max():.4g} W, "
               f"{int((p <= 1e-12).sum())} silent slots")
    z = result.trajectory_m[:, 2]
    click.echo(f"  altitude               {z.min():.1f} .. {z.max():.1f} m")
    click.echo(f"  iterations             {result.iterations} ({'converged' if result.converged else 'not converged'})")
    click.echo(f"  status                 {result.message} ({result.wall_time_s:.2f} s)")
    if out is not None:
        click.echo(f"  written                {out}")


# --------------------------------------------------------------------------- #
def main(argv: list[str] | None = None) -> int:
    """Console-script entry point. Returns (and exits with) the status code."""
    command = app
    args = sys.argv[1:] if argv is None else argv
    try:
        command.main(args=args, prog_name="uav-secrecy", standalone_mode=False)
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
    return _exit(0, argv)


def _exit(code: int, argv: list[str] | None) -> int:
    if argv is None:
        sys.exit(code)
    return code


if __name__ == "__main__":  # pragma: no cover
    main()
