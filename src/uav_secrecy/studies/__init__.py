"""Studies at scale: many mobile-UAV cases from one spec, run in parallel into an SQLite store.

Pipeline
--------
:func:`load_spec` (validate a TOML spec, see :mod:`.spec` for the format) ->
:func:`expand_cases` (deterministic cases, random topologies by rejection sampling) ->
:func:`run_study` (local process pool or Dask; each finished case committed at once; reruns
resume) -> :func:`export_store` (CSV/Parquet) and :func:`plot_study` (figures).

Example
-------
>>> import pathlib
>>> from uav_secrecy.studies import expand_cases, load_spec
>>> spec = load_spec(pathlib.Path(__file__).parent / "examples" / "study_uncertainty.toml")  # shipped examples
>>> spec.num_cases, len(expand_cases(spec)), spec.swept_keys
(12, 12, ['nodes.eavesdropper_uncertainty_m'])
"""


from ..lazy import lazy_attributes

#: public name -> submodule (imported on first use: the CLI registers the study commands without NumPy)
_LAZY = {
    "export_store": "export",
    "matched_gains": "plots",
    "plot_study": "plots",
    "SweepReport": "runner",
    "run_case": "runner",
    "run_cases": "runner",
    "run_study": "runner",
    "summarize": "runner",
    "StudyCase": "spec",
    "StudySpec": "spec",
    "TopologySpec": "spec",
    "case_key": "spec",
    "draw_topology": "spec",
    "expand_cases": "spec",
    "load_spec": "spec",
    "parse_spec": "spec",
    "SCHEMA_VERSION": "store",
    "Store": "store",
}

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


__getattr__ = lazy_attributes(__name__, _LAZY, globals())
