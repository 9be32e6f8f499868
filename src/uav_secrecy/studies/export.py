"""Export a study store to CSV (always available) or Parquet (needs pyarrow: the ``[parquet]`` extra).

One row per (study, case). Columns: ``study``, ``topology``, ``receivers``, ``eavesdroppers``, one
column per grid key (named by the dotted key, e.g. ``mission.duration_s``), then the case columns
of :mod:`.store` (``case_key``, ``scheme``, ``mode``, ``method``, ``status``, ``error``, rates, bound,
gap, timings, ``package_version``, ``scenario_json``, ...). With ``arrays=True`` (the default) the
arrays ``trajectory_m``, ``power_w`` and ``secrecy_rate_bps_hz`` are included: JSON text in CSV,
nested list columns in Parquet.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

from ..fileio import atomic_write
from ..scenario import ScenarioError
from .store import ARRAY_COLUMNS, CASE_COLUMNS, Store

__all__ = ["export_store", "table"]

FORMATS = ("csv", "parquet")


def table(store: Store, study: str | None = None, *, arrays: bool = True) -> tuple[list[str], list[dict[str, Any]]]:
    """(columns, rows) of the export; arrays as Python lists."""
    study = store.resolve_study(study)
    rows = list(store.rows(study, arrays=arrays))
    grid_keys: list[str] = []
    for r in rows:
        for k in r["params"]:
            if k not in grid_keys:
                grid_keys.append(k)
    case_cols = [c for c in CASE_COLUMNS if arrays or c not in ARRAY_COLUMNS]
    columns = ["study", "topology", "receivers", "eavesdroppers", *grid_keys, *case_cols]
    out = []
    for r in rows:
        d = {c: r.get(c) for c in columns if c not in grid_keys}
        for k in grid_keys:
            d[k] = r["params"].get(k)
        for c in ARRAY_COLUMNS:
            if arrays and d.get(c) is not None:
                d[c] = d[c].tolist()
        out.append(d)
    return columns, out


def export_store(store: Store, out: str | Path, *, fmt: str | None = None, study: str | None = None,
                 arrays: bool = True) -> tuple[Path, int]:
    """Write the store to ``out`` (format from ``fmt`` or the suffix); returns (path, rows).

    Atomic (:func:`uav_secrecy.fileio.atomic_write`): ``out`` is either the complete new file or untouched,
    and gets the mode ``0666 & ~umask``.
    """
    out = Path(out)
    fmt = fmt or {".csv": "csv", ".parquet": "parquet", ".pq": "parquet"}.get(out.suffix.lower())
    if fmt not in FORMATS:
        raise ScenarioError("--format", f"cannot tell the format of '{out}'; use a .csv or .parquet file name "
                                        "or --format csv|parquet")
    directory = out.parent if str(out.parent) else Path(".")
    if not directory.is_dir():
        raise ScenarioError("--out", f"directory '{directory}' does not exist; create it first")
    if fmt == "parquet":
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            raise ScenarioError("--format", "Parquet export needs pyarrow; install the extra with "
                                            "pip install 'uav-secrecy[parquet]' (or export to .csv)") from None
    columns, rows = table(store, study, arrays=arrays)

    def write(tmp: Path) -> None:
        if fmt == "csv":
            with open(tmp, "w", newline="", encoding="utf-8") as fh:
                w = csv.DictWriter(fh, fieldnames=columns)
                w.writeheader()
                for r in rows:
                    w.writerow({k: (json.dumps(v) if isinstance(v, (list, dict)) else v) for k, v in r.items()})
            return
        schema_types = {c: pa.list_(pa.list_(pa.float64())) if c == "trajectory_m" else pa.list_(pa.float64())
                        for c in ARRAY_COLUMNS}
        arrays_out = []
        for c in columns:
            vals = [r.get(c) for r in rows]
            if c in schema_types:
                arrays_out.append(pa.array(vals, type=schema_types[c]))
            elif any(isinstance(v, (list, dict)) for v in vals):
                arrays_out.append(pa.array([None if v is None else json.dumps(v) for v in vals], type=pa.string()))
            else:
                try:
                    arrays_out.append(pa.array(vals))
                except (pa.ArrowInvalid, pa.ArrowTypeError):  # mixed types in a grid column
                    arrays_out.append(pa.array([None if v is None else str(v) for v in vals], type=pa.string()))
        pq.write_table(pa.Table.from_arrays(arrays_out, names=columns), str(tmp))

    atomic_write(out, write)  # temp file + rename; mode 0666 & ~umask like any other file
    return out, len(rows)
