"""Studies at scale: many mobile-UAV cases from one spec, run in parallel into an SQLite store.

Pipeline
--------
:func:`load_spec` (validate a TOML spec, see :mod:`.spec` for the format) ->
:func:`expand_cases` (deterministic cases, random topologies by rejection sampling) ->
:func:`run_study` (local process pool or Dask; each finished case committed at once; reruns
resume) -> :func:`export_store` (CSV/Parquet) and :func:`plot_study` (figures).

Example
-------
>>> from uav_secrecy.studies import load_spec, Store, run_study    # doctest: +SKIP
>>> spec = load_spec("examples/study_quick.toml")                   # doctest: +SKIP
>>> with Store("quick.sqlite") as store:                            # doctest: +SKIP
...     report = run_study(spec, store, jobs=2)
"""

from .export import export_store
from .plots import matched_gains, plot_study
from .runner import SweepReport, run_case, run_cases, run_study, summarize
from .spec import StudyCase, StudySpec, TopologySpec, case_key, draw_topology, expand_cases, load_spec, parse_spec
from .store import SCHEMA_VERSION, Store

__all__ = [
    "SCHEMA_VERSION",
    "Store",
    "StudyCase",
    "StudySpec",
    "SweepReport",
    "TopologySpec",
    "case_key",
    "draw_topology",
    "expand_cases",
    "export_store",
    "load_spec",
    "matched_gains",
    "parse_spec",
    "plot_study",
    "run_case",
    "run_cases",
    "run_study",
    "summarize",
]
