"""Click commands ``sweep``, ``export`` and ``plot-study`` (register them with ``app.add_command``).

Bad input raises :class:`~uav_secrecy.scenario.ScenarioError`, which the main CLI prints as one
line and turns into exit status 2. ``python -m uav_secrecy.studies.cli`` runs the three commands
on their own with the same error handling.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import click

from ..progress import ProgressReporter
from ..validation import ScenarioError

__all__ = ["export", "main", "plot_study", "study_group", "sweep"]


#: the example study specs shipped with the package (``studies/examples/study_<name>.toml``), by name
EXAMPLES = {p.stem[len("study_"):].replace("_", "-"): p
            for p in sorted((Path(__file__).parent / "examples").glob("study_*.toml"))}


def _default_store(spec_path: Path) -> Path:
    return Path(f"{spec_path.stem}.sqlite")


def _case_label(rec) -> str:
    """The bar's label for a finished case record (``proposed/colluding``, ``... FAILED``)."""
    if rec is None:
        return ""
    return f"{rec['scheme']}/{rec['mode']}" + ("" if rec["status"] == "ok" else " FAILED")


def _fmt(v, spec: str = ".4f") -> str:
    return "-" if v is None else format(v, spec)


def _print_summary(report) -> None:
    s = report.summary
    state = "INTERRUPTED" if report.interrupted else "done"
    click.echo(f"Study '{report.study}' {state}: {report.total} cases, {report.skipped} already in the store, "
               f"{report.ran} run now ({report.ok} ok, {report.failed} failed) in {report.wall_time_s:.1f} s "
               f"on {report.workers} {report.backend} worker(s)")
    click.echo(f"  store {report.store}: {s['ok']} ok, {s['failed']} failed of {s['cases']} stored; "
               f"median case time {_fmt(s['median_case_time_s'], '.2f')} s, "
               f"total {s['total_case_time_s']:.1f} s of solver time")
    if s["median_rate_bps_hz"]:
        click.echo("  median average secrecy rate (bps/Hz):")
        for k, v in s["median_rate_bps_hz"].items():
            click.echo(f"    {k:<32} {v:.4f}")
    for mode, g in s["gain_3d_over_2d"].items():
        rel = g["median_relative_gain"]
        click.echo(f"  3D over 2D, {mode}: median gain {_fmt(g['median_gain_bps_hz'])} bps/Hz"
                   f"{'' if rel is None else f' ({100 * rel:+.1f} %)'}, positive in "
                   f"{100 * g['share_positive']:.0f} % of {g['pairs']} matched pairs")
    if s["failed"]:
        click.echo(f"  failures ({s['failed']}; rerun with --retry-failed after fixing):")
        for f in s["failures"]:
            click.echo(f"    {f['case_key']} {f['scheme']}/{f['mode']}: {f['error'][:160]}")


@click.command("sweep")
@click.argument("spec", type=click.Path(path_type=Path), required=False)
@click.option("--example", type=click.Choice(sorted(EXAMPLES)), default=None,
              help="Print an example study spec to stdout and exit, e.g. `uav-secrecy sweep --example quick > "
                   "study.toml` (the examples ship with the package).")
@click.option("--store", "store_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="SQLite result store [default: <spec name>.sqlite in the current directory].")
@click.option("--jobs", type=click.IntRange(1, 1024), default=None, help="Local worker processes [default: all cores].")
@click.option("--dask", "dask_address", default=None, metavar="ADDRESS",
              help="Run on a Dask distributed cluster (tcp://HOST:PORT, or 'local[:N]' for a LocalCluster); "
                   "needs the [dask] extra.")
@click.option("--dask-timeout", type=click.FloatRange(0.1, 3600), default=60.0, show_default=True, metavar="SECONDS",
              help="With --dask: how long to wait for the scheduler and its first worker.")
@click.option("--retry-failed", is_flag=True, help="Rerun cases recorded as failed (finished ok cases are kept).")
@click.option("--dry-run", is_flag=True, help="Validate the spec and count the cases; run nothing.")
@click.option("--json", "as_json", is_flag=True, help="Print the report as JSON (no progress output).")
@click.option("--no-progress", is_flag=True, help="No progress output (the bar on a terminal, the plain lines on stderr otherwise).")
def sweep(spec: Path | None, example: str | None, store_path: Path | None, jobs: int | None,
          dask_address: str | None, dask_timeout: float, retry_failed: bool, dry_run: bool, as_json: bool,
          no_progress: bool) -> None:
    """Run every case of the study SPEC (TOML) into an SQLite store; reruns resume where it stopped."""
    if example is not None:
        click.echo(EXAMPLES[example].read_text(encoding="utf-8"), nl=False)
        return
    if spec is None:
        raise click.UsageError("missing the study SPEC file; give one, or write an example with "
                               "`uav-secrecy sweep --example quick > study.toml`")
    from .runner import connect_dask, parse_dask_address, run_study
    from .spec import expand_cases, load_spec
    from .store import Store

    if dask_address is not None:
        parse_dask_address(dask_address)  # a malformed address fails at once, before anything is created
    study = load_spec(spec)  # validates everything before any work starts
    if jobs is not None and dask_address is not None:
        raise ScenarioError("--jobs", "cannot be combined with --dask (the cluster decides); drop one of them")
    store_path = store_path or _default_store(spec)
    if dry_run:
        cases = expand_cases(study)
        info = {"study": study.name, "cases": len(cases), "schemes": list(study.schemes), "modes": list(study.modes),
                "methods": list(study.methods), "grid": {k: list(v) for k, v in study.grid},
                "topologies": None if study.topologies is None else study.topologies.count,
                "store": str(store_path)}
        if store_path.exists():
            with Store(store_path, create=False) as st:
                done = st.finished_keys()
            info["already_stored"] = sum(c.key in done for c in cases)
        click.echo(json.dumps(info, indent=2) if as_json else
                   f"Study '{study.name}': {len(cases)} cases ({', '.join(f'{k}: {len(v)}' for k, v in study.grid)}"
                   f"{', ' if study.grid else ''}topologies: {info['topologies'] or '-'}, schemes: {len(study.schemes)}, "
                   f"modes: {len(study.modes)}, methods: {len(study.methods)})"
                   + (f"; {info['already_stored']} already in {store_path}" if "already_stored" in info else ""))
        return
    # connected, with at least one worker (or failed), before the store file is created: nothing left behind
    client, close = connect_dask(dask_address, timeout_s=dask_timeout) if dask_address is not None else (None, None)
    try:
        with Store(store_path) as store:
            with ProgressReporter("sweep", enabled=not (as_json or no_progress)) as advance:
                def bar(done: int, total: int, rec) -> None:
                    advance(done, total, _case_label(rec))

                def on_start(total: int, skipped: int) -> None:
                    if not as_json:
                        click.echo(f"Study '{study.name}': {total} cases, {skipped} already in {store_path}, "
                                   f"{total - skipped} to run", err=True)

                report = run_study(study, store, jobs=jobs, dask=client, progress=bar, retry_failed=retry_failed,
                                   on_start=on_start)
    finally:
        if close is not None:
            close()
    if as_json:
        click.echo(json.dumps(report.to_dict(), indent=2, allow_nan=False, default=str))
    else:
        _print_summary(report)
    if report.interrupted:
        click.echo("interrupted: finished cases are stored; rerun the same command to resume", err=True)
        raise click.Abort()  # the CLI prints "error: interrupted" and exits 130


@click.command("export")
@click.argument("store_path", metavar="STORE", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--out", "-o", type=click.Path(dir_okay=False, path_type=Path), required=True,
              help="Output file (.csv or .parquet).")
@click.option("--format", "fmt", type=click.Choice(["csv", "parquet"]), default=None,
              help="Output format [default: from the --out suffix].")
@click.option("--study", default=None, help="Only this study [default: the only one, or all].")
@click.option("--no-arrays", is_flag=True, help="Leave out trajectory/power/rate arrays.")
def export(store_path: Path, out: Path, fmt: str | None, study: str | None, no_arrays: bool) -> None:
    """Export a study STORE to CSV or Parquet (one row per case)."""
    from .export import export_store
    from .store import Store

    with Store(store_path, create=False, key="STORE") as store:
        path, n = export_store(store, out, fmt=fmt, study=study, arrays=not no_arrays)
    click.echo(f"wrote {n} rows to {path}")


@click.command("plot-study")
@click.argument("store_path", metavar="STORE", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--out", "-o", type=click.Path(file_okay=False, path_type=Path), default=Path("study-figures"),
              show_default=True, help="Output directory.")
@click.option("--study", default=None, help="Only this study [default: the only one, or all].")
@click.option("--x", "keys", multiple=True, help="Key for a rate-vs-key plot (repeatable) [default: swept keys].")
@click.option("--format", "fmt", type=click.Choice(["png", "pdf", "svg"]), default="png", show_default=True)
def plot_study(store_path: Path, out: Path, study: str | None, keys: tuple[str, ...], fmt: str) -> None:
    """Figures from a study STORE: CDF of the 3D gain over 2D, rate CDFs, rate vs swept keys."""
    from .plots import plot_study as _plot
    from .store import Store

    with Store(store_path, create=False, key="STORE") as store:
        files = _plot(store, out, study=study, keys=list(keys) or None, fmt=fmt)
    for f in files:
        click.echo(f"wrote {f}")


@click.group("studies", context_settings={"help_option_names": ["-h", "--help"]})
def study_group() -> None:
    """Studies at scale: sweep, export, plot-study."""


study_group.add_command(sweep)
study_group.add_command(export)
study_group.add_command(plot_study)


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry point (``python -m uav_secrecy.studies.cli``); exit 2 on bad input."""
    try:
        rc = study_group.main(args=sys.argv[1:] if argv is None else argv, prog_name="uav-secrecy",
                              standalone_mode=False)
    except ScenarioError as exc:
        click.echo(f"error: {exc}", err=True)
        return 2
    except click.UsageError as exc:
        click.echo(f"error: {' '.join(exc.format_message().split())}", err=True)
        return 2
    except click.exceptions.Exit as exc:
        return exc.exit_code
    except (click.Abort, KeyboardInterrupt):
        click.echo("error: interrupted", err=True)
        return 130
    except Exception as exc:
        if os.environ.get("UAV_SECRECY_DEBUG"):
            raise
        click.echo(f"error: internal error {type(exc).__name__}: {' '.join(str(exc).split())[:300]}", err=True)
        return 1
    return rc if isinstance(rc, int) else 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
