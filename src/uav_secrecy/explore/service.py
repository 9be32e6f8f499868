"""The explorer's computations, free of any web framework: request validation, the solves behind each
endpoint, the downloads. Every function takes plain JSON-like input and raises
:class:`~uav_secrecy.scenario.ScenarioError` (one line, the CLI's wording) on bad input.
"""

from __future__ import annotations

import io
import json
import math
import time
from typing import Any, Mapping

import numpy as np

from ..channels import MODELS
from ..results import to_jsonable
from ..scenario import Scenario, ScenarioError
from ..vocabulary import DEFAULT_2D_ALTITUDE_M, JAMMER_SCHEMES, SCHEMES

__all__ = [
    "BOUND_SECONDS", "FIXED_ALTITUDE_M", "HEATMAP_CELLS", "JAMMER_END_OFFSET_M", "JAMMER_SCHEMES",
    "JAMMER_START_OFFSET_M", "LIVE_INIT", "MAX_NODES", "MAX_SLOTS", "NO_JAMMING_CERTIFICATE", "SCHEMES", "STATIC_JAMMER_SCHEMES", "Request",
    "bound_payload", "default_jammer", "figure_png", "heatmap_payload", "initial_state", "parse_request", "plan_json",
    "schemes_for", "solve_payload", "static_payload", "view_extent",
]

FIXED_ALTITUDE_M = DEFAULT_2D_ALTITUDE_M     # altitude of the 2d scheme (the CLI's default --altitude-m)
#: initial trajectory of the live solves: the paper's fly-hover-fly start (Remark 1). The library's default,
#: "multistart", is never worse but several solves long, too slow for the 300 ms edit-to-screen target; the
#: certificate's gap says how far the shown plan can be from the best.
LIVE_INIT = "fhf"
MAX_SLOTS = 2000             # interactive limit: the solve must stay well under a second
MAX_NODES = 50               # per kind (receivers, eavesdroppers)
HEATMAP_CELLS = 100          # live heat map: about 100 x 100 locations (the Fig. 2 map is 401 x 401)
HEATMAP_CELLS_RANGE = (10, 200)
BOUND_SECONDS = 2.5          # deterministic budget of the live certificate, in bounds.WORK_PER_SECOND units
_OVERRIDE_KEYS = ("nodes.eavesdropper_mode", "nodes.eavesdropper_uncertainty_m", "mission.duration_s",
                  "mission.average_power_dbm", "mission.slot_s")
#: where "add jammer" puts the jammer: these offsets from the transmitter's start and end (the preset paper-jammer's)
JAMMER_START_OFFSET_M = (0.0, -20.0, 0.0)
JAMMER_END_OFFSET_M = (20.0, 0.0, 0.0)
NO_JAMMING_CERTIFICATE = "no certificate for the jamming problem (the bound covers the transmitter alone)"
_REQUEST_KEYS = {"client", "edit", "scenario", "overrides", "scheme", "extent", "cells", "name", "which"}
_MAX_EXTENT_M = 1e6


class Request:
    """A validated explorer request: the scenario (with the control overrides applied) and the controls."""

    def __init__(self, scenario: Scenario, scheme: str, client: str, edit: int,
                 extent: tuple[float, float, float, float] | None, cells: int, which: str):
        self.scenario = scenario
        self.scheme = scheme
        self.client = client
        self.edit = edit
        self.extent = extent
        self.cells = cells
        self.which = which


def _number(value: Any, key: str, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(float(value)):
        raise ScenarioError(key, f"expected {what}, got {_short(value)}")
    return float(value)


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def parse_request(body: Any) -> Request:
    """Validate a request body ``{"scenario": {...TOML schema...}, "overrides": {dotted key: value},
    "scheme": ..., "client": ..., "edit": ..., "extent": [x0, x1, y0, y1], "cells": n, "which": ...}``.

    The scenario is built with :meth:`Scenario.from_dict` and the controls applied with
    :meth:`Scenario.with_overrides`, so bad values get the CLI's one-line messages.
    """
    if not isinstance(body, Mapping):
        raise ScenarioError(None, "request body must be a JSON object with a 'scenario' table; reload the page")
    for key in body:
        if key not in _REQUEST_KEYS:
            raise ScenarioError(str(key)[:40], f"unknown request field; use {', '.join(sorted(_REQUEST_KEYS))}")
    if "scenario" not in body:
        raise ScenarioError("scenario", "missing; send the scenario as a table in the TOML schema")
    name = body.get("name", "explorer")
    if not isinstance(name, str) or not name or len(name) > 80 or not name.replace("-", "").replace("_", "").isalnum():
        raise ScenarioError("name", f"expected a short name of letters, digits, '-' or '_', got {_short(name)}")
    sc = Scenario.from_dict(body["scenario"], name=name)
    overrides = body.get("overrides", {})
    if not isinstance(overrides, Mapping):
        raise ScenarioError("overrides", f"expected a table of dotted keys, got {_short(overrides)}")
    for key in overrides:
        if key not in _OVERRIDE_KEYS:
            raise ScenarioError(str(key)[:60], f"not an explorer control; use one of {', '.join(_OVERRIDE_KEYS)}")
    if overrides:
        if sc.mission is None:
            raise ScenarioError("mission", "the scenario has no [mission] table; add one to plan a mobile flight")
        sc = sc.with_overrides(dict(overrides))
    if sc.mission is None:
        raise ScenarioError("mission", "the scenario has no [mission] table; add one to plan a mobile flight")
    n = sc.mission.num_slots
    if n > MAX_SLOTS:
        raise ScenarioError("mission.slot_s", f"{n} slots is too many for the live explorer (max {MAX_SLOTS}); "
                                              "use longer slots or a shorter mission (the CLI has no such limit)")
    for key, count in (("nodes.receivers", sc.nodes.num_receivers), ("nodes.eavesdroppers", sc.nodes.num_eavesdroppers)):
        if count > MAX_NODES:
            raise ScenarioError(key, f"{count} nodes is too many for the live explorer (max {MAX_NODES}); remove some")
    scheme = body.get("scheme", "proposed")
    offered = schemes_for(sc)
    if scheme not in offered:
        if sc.jammer is not None and scheme in SCHEMES:
            raise ScenarioError("scheme", f"{_short(scheme)} is a single-UAV scheme; with the jammer choose one of "
                                          f"{', '.join(repr(s) for s in offered)}, or remove the jammer")
        if sc.jammer is not None and scheme in JAMMER_SCHEMES:
            raise ScenarioError("scheme", f"{_short(scheme)} moves the jammer; a static jammer (jammer.fixed_m) takes "
                                          "scheme 'proposed'")
        if sc.jammer is None and scheme in JAMMER_SCHEMES:
            raise ScenarioError("scheme", f"{_short(scheme)} needs a jammer; add one or choose one of "
                                          f"{', '.join(repr(s) for s in offered)}")
        raise ScenarioError("scheme", f"unknown value {_short(scheme)}; choose one of {', '.join(repr(s) for s in offered)}")
    client = body.get("client", "")
    if not isinstance(client, str) or len(client) > 64:
        raise ScenarioError("client", f"expected a short string id, got {_short(client)}")
    edit = body.get("edit", 0)
    if isinstance(edit, bool) or not isinstance(edit, int) or not (0 <= edit < 2 ** 53):
        raise ScenarioError("edit", f"expected a non-negative integer edit id, got {_short(edit)}")
    extent = body.get("extent")
    if extent is not None:
        if not isinstance(extent, (list, tuple)) or len(extent) != 4:
            raise ScenarioError("extent", f"expected [x_min, x_max, y_min, y_max] in m, got {_short(extent)}")
        x0, x1, y0, y1 = (_number(v, "extent", "[x_min, x_max, y_min, y_max] in m") for v in extent)
        if not (x0 < x1 and y0 < y1) or max(abs(x0), abs(x1), abs(y0), abs(y1)) > _MAX_EXTENT_M:
            raise ScenarioError("extent", f"expected x_min < x_max and y_min < y_max within {_MAX_EXTENT_M:g} m, "
                                          f"got {_short(extent)}")
        extent = (x0, x1, y0, y1)
    cells = body.get("cells", HEATMAP_CELLS)
    lo, hi = HEATMAP_CELLS_RANGE
    if isinstance(cells, bool) or not isinstance(cells, int) or not (lo <= cells <= hi):
        raise ScenarioError("cells", f"expected an integer in [{lo}, {hi}], got {_short(cells)}")
    which = body.get("which", "plan")
    if which not in ("plan", "map"):
        raise ScenarioError("which", f"unknown figure {_short(which)}; use 'plan' or 'map'")
    return Request(sc, scheme, client, edit, extent, cells, which)


# --------------------------------------------------------------------------- #
#: a static jammer (``jammer.fixed_m``) does not fly: only the joint design applies
STATIC_JAMMER_SCHEMES = ("proposed",)


def schemes_for(scenario: Scenario) -> tuple[str, ...]:
    """The schemes the explorer offers: the jammer's with a ``[jammer]`` (``proposed`` alone for a static one),
    the single-UAV ones without."""
    if scenario.jammer is None:
        return SCHEMES
    return STATIC_JAMMER_SCHEMES if scenario.jammer.is_static else JAMMER_SCHEMES


def _jammer_points(scenario: Scenario) -> list[tuple[float, ...]]:
    jc = scenario.jammer
    if jc is None:
        return []
    return [jc.fixed_m] if jc.is_static else [jc.start_m, jc.end_m]


def default_jammer(scenario: Scenario) -> dict[str, Any]:
    """The ``[jammer]`` table "add jammer" puts in: a flying jammer that starts and ends near the transmitter's
    start and end (:data:`JAMMER_START_OFFSET_M`, :data:`JAMMER_END_OFFSET_M`), the other limits the transmitter's."""
    m = scenario.mission
    return {"start_m": [float(a + b) for a, b in zip(m.start_m, JAMMER_START_OFFSET_M)],
            "end_m": [float(a + b) for a, b in zip(m.end_m, JAMMER_END_OFFSET_M)]}


def view_extent(scenario: Scenario, margin: float = 0.12) -> list[float]:
    """A square view (x_min, x_max, y_min, y_max) in m holding every node, the start and the end (the
    transmitter's and the jammer's)."""
    pts = [scenario.nodes.receivers, scenario.nodes.eavesdroppers.reshape(-1, 2)]
    if scenario.mission is not None:
        pts.append(np.array([scenario.mission.start_m[:2], scenario.mission.end_m[:2]]))
    if scenario.jammer is not None:
        pts.append(np.array([p[:2] for p in _jammer_points(scenario)]))
    p = np.concatenate(pts, axis=0)
    lo, hi = p.min(axis=0), p.max(axis=0)
    centre = (lo + hi) / 2
    half = max(float(np.max(hi - lo)) / 2 * (1 + 2 * margin), 100.0)
    return [float(centre[0] - half), float(centre[0] + half), float(centre[1] - half), float(centre[1] + half)]


def initial_state(scenario: Scenario) -> dict[str, Any]:
    """What the page starts from: the scenario (TOML schema), its name, the view, the limits."""
    m = scenario.mission
    data = scenario.to_dict()
    radius = data["nodes"].pop("eavesdropper_uncertainty_m", 0.0)  # a control of the page, sent as an override
    return {
        "name": scenario.name if scenario.name.replace("-", "").replace("_", "").isalnum() else "explorer",
        "scenario": data,
        "scheme": "proposed",
        "schemes": list(schemes_for(scenario)),
        "single_schemes": list(SCHEMES),
        "jammer_schemes": list(JAMMER_SCHEMES),
        "static_jammer_schemes": list(STATIC_JAMMER_SCHEMES),
        # "add jammer": the table's start and end are these offsets from the transmitter's current start and end
        "jammer_offsets_m": {"start_m": list(JAMMER_START_OFFSET_M), "end_m": list(JAMMER_END_OFFSET_M)},
        "no_jamming_certificate": NO_JAMMING_CERTIFICATE,
        "extent": view_extent(scenario),
        "cells": HEATMAP_CELLS,
        "fixed_altitude_m": FIXED_ALTITUDE_M,
        "bound_seconds": BOUND_SECONDS,
        # the channel models and the menus of their own keys (default first): the page's channel selector
        "channel_models": {m.name: {k: list(v) for k, v in m.config_choices.items()} for m in MODELS},
        "controls": {
            "nodes.eavesdropper_mode": scenario.nodes.eavesdropper_mode,
            # the robust design's radius (one number for all, or one per eavesdropper); 0: the paper's model
            "nodes.eavesdropper_uncertainty_m": radius,
            "mission.duration_s": m.duration_s,
            "mission.average_power_dbm": m.average_power_dbm,
            "mission.slot_s": m.slot_s,
        },
    }


def _mobile(scenario: Scenario, scheme: str):
    from ..mobile import solve_mobile

    return solve_mobile(scenario, scheme=scheme, fixed_altitude_m=FIXED_ALTITUDE_M, init=LIVE_INIT)


def _jammer_part(res) -> dict[str, Any]:
    """The jammer of a plan for the page: its flown path (start, slots, end; a static jammer's point in every
    slot) and its power per slot."""
    static = res.jammer_start_m is None
    return {"static": static, "path_m": res.full_jammer_trajectory_m(), "power_w": res.jammer_power_w,
            "start_m": None if static else res.jammer_start_m, "end_m": None if static else res.jammer_end_m}


def solve_payload(req: Request) -> dict[str, Any]:
    """The plan of ``req.scheme`` (``mobile --json`` format) and the average secrecy rate of every scheme
    offered (``schemes``); with a jammer also its path and power (``jammer``) and the proposed design's rate
    without it (``no_jammer_rate_bps_hz``). For a duration too short for the mission, the one-line message and
    the shortest feasible duration instead of a plan."""
    from ..initial import MissionInfeasibleError, shortest_feasible_duration

    t0 = time.perf_counter()
    sc = req.scenario
    offered = schemes_for(sc)
    out: dict[str, Any] = {"edit": req.edit, "scheme": req.scheme, "schemes": list(offered)}
    rates: dict[str, Any] = {}
    notes: dict[str, str] = {}
    plan = None
    for scheme in (req.scheme,) + tuple(s for s in offered if s != req.scheme):
        try:
            res = _mobile(sc, scheme)
        except MissionInfeasibleError as exc:
            if scheme == req.scheme:
                out.update(status="infeasible", message=str(exc))
                try:
                    out["shortest_feasible_s"] = shortest_feasible_duration(
                        sc, fixed_altitude_m=FIXED_ALTITUDE_M if scheme == "2d" else None)
                except MissionInfeasibleError:
                    out["shortest_feasible_s"] = None
                if scheme != "2d":  # the other schemes share the proposed scheme's flight constraints
                    break
                continue
            rates[scheme] = None
            notes[scheme] = str(exc)
            continue
        rates[scheme] = res.average_secrecy_rate_bps_hz
        if scheme == req.scheme:
            plan = res
    if plan is not None:
        out.update(status="ok", plan=plan.to_dict())
        if plan.jammer_trajectory_m is not None:
            out["jammer"] = _jammer_part(plan)
            out["no_jammer_rate_bps_hz"] = plan.no_jammer_average_secrecy_rate_bps_hz
    out["rates"] = rates
    out["notes"] = notes
    out["solve_ms"] = 1000 * (time.perf_counter() - t0)
    return to_jsonable(out)


def heatmap_payload(req: Request) -> dict[str, Any]:
    """Secrecy rate at the optimal altitude on a ``cells`` x ``cells`` grid over the view (P1-I.2 /
    P1-II.2 at ``uav.max_power_dbm``; the worst case over the uncertainty disks when there are any). The
    transmitter alone: a jammer is not part of the quasi-stationary problem."""
    from ..static import altitude_region_map

    t0 = time.perf_counter()
    sc = req.scenario.without_jammer()
    extent = req.extent or tuple(view_extent(sc))
    span = max(extent[1] - extent[0], extent[3] - extent[2])
    amap = altitude_region_map(sc, extent_m=extent, spacing_m=span / req.cells)
    rate = np.asarray(amap.secrecy_rate_bps_hz, dtype=float)
    return to_jsonable({
        "edit": req.edit,
        "mode": amap.mode,
        "power_dbm": sc.uav.max_power_dbm,
        "x_m": np.round(amap.x_m, 3),
        "y_m": np.round(amap.y_m, 3),
        "rate_bps_hz": np.round(rate, 5),
        "rate_max_bps_hz": float(rate.max()) if rate.size else 0.0,
        "heatmap_ms": 1000 * (time.perf_counter() - t0),
    })


def static_payload(req: Request) -> dict[str, Any]:
    """The optimal quasi-stationary placement (P1-I / P1-II, :func:`solve_static`, certified) of the transmitter
    alone (a jammer is not part of this problem)."""
    from ..static import solve_static

    t0 = time.perf_counter()
    st = solve_static(req.scenario.without_jammer())
    return to_jsonable({
        "edit": req.edit, "mode": st.eavesdropper_mode, "power_dbm": req.scenario.uav.max_power_dbm,
        "static": {"position_m": st.position_m, "secrecy_rate_bps_hz": st.secrecy_rate_bps_hz,
                   "power_w": st.power_w, "benchmark_secrecy_rate_bps_hz": st.benchmark_secrecy_rate_bps_hz},
        "static_ms": 1000 * (time.perf_counter() - t0),
    })


def bound_payload(scenario_dict: Mapping[str, Any], name: str, scheme: str, edit: int,
                  seconds: float = BOUND_SECONDS) -> dict[str, Any]:
    """The certified upper bound for the scheme's problem, with a deterministic budget of ``seconds``
    (``bounds.WORK_PER_SECOND`` units), and its gap to the plan of ``scheme``. Runs in the worker process.
    With a jammer: ``status: "unavailable"`` (the bound covers one UAV)."""
    from .. import bounds
    from ..initial import MissionInfeasibleError

    t0 = time.perf_counter()
    sc = Scenario.from_dict(scenario_dict, name=name)
    if sc.jammer is not None:
        return {"edit": edit, "status": "unavailable", "message": NO_JAMMING_CERTIFICATE}
    try:
        plan = _mobile(sc, scheme)
    except MissionInfeasibleError as exc:
        return {"edit": edit, "status": "infeasible", "message": str(exc)}
    res = bounds.upper_bound(sc, scheme=scheme, fixed_altitude_m=FIXED_ALTITUDE_M, plans=[plan.trajectory_m],
                             polish=False, work_limit=seconds * bounds.WORK_PER_SECOND)
    rate = plan.average_secrecy_rate_bps_hz
    return to_jsonable({
        "edit": edit, "status": "ok", "scheme": scheme,
        "upper_bound_bps_hz": res.upper_bound_bps_hz,
        "plan_rate_bps_hz": rate,
        "gap": bounds.relative_gap(res.upper_bound_bps_hz, rate),
        "best_plan_rate_bps_hz": res.plan_rate_bps_hz,
        "cell_m": res.cell_m,
        "budget_s": seconds,
        "work_limit": seconds * bounds.WORK_PER_SECOND,   # the deterministic budget, in cell operations
        "bound_ms": 1000 * (time.perf_counter() - t0),
    })


# --------------------------------------------------------------------------- #
# Downloads
# --------------------------------------------------------------------------- #
def plan_json(req: Request) -> str:
    """The plan of ``req.scheme`` in the ``uav-secrecy mobile --json`` format (without the bound)."""
    res = _mobile(req.scenario, req.scheme)
    return json.dumps(res.to_dict(), indent=2, allow_nan=False) + "\n"


def figure_png(req: Request) -> bytes:
    """``which="plan"``: :meth:`MobileResult.plot` (trajectory, altitude, power, rate);
    ``which="map"``: the explorer's top view (heat map, quasi-stationary optimum, trajectory by power)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    res = _mobile(req.scenario, req.scheme)
    buf = io.BytesIO()
    if req.which == "plan":
        fig = res.plot()
    else:
        fig = _top_view_figure(req, res)
    try:
        fig.savefig(buf, format="png", dpi=110)
    finally:
        plt.close(fig)
    return buf.getvalue()


def _top_view_figure(req: Request, res):
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    from ..plotting import JAMMER_COLOUR, draw_nodes
    from ..static import altitude_region_map, solve_static

    sc = req.scenario
    extent = req.extent or tuple(view_extent(sc))
    span = max(extent[1] - extent[0], extent[3] - extent[2])
    alone = sc.without_jammer()  # the heat map and the quasi-stationary optimum: the transmitter alone
    amap = altitude_region_map(alone, extent_m=extent, spacing_m=span / req.cells)
    st = solve_static(alone)
    fig, ax = plt.subplots(figsize=(7.5, 6.4 if sc.jammer is None else 7.4), constrained_layout=True)
    mesh = ax.pcolormesh(amap.x_m, amap.y_m, amap.secrecy_rate_bps_hz, shading="nearest", cmap="viridis", vmin=0.0)
    fig.colorbar(mesh, ax=ax, label=f"secrecy rate at optimal altitude, P = {sc.uav.max_power_dbm:g} dBm (bps/Hz)")
    full = res.full_trajectory_m()
    seg = np.stack([full[:-1, :2], full[1:, :2]], axis=1)
    power = np.concatenate([res.power_w[:1], res.power_w, res.power_w[-1:]])
    lc = LineCollection(seg, cmap="plasma", linewidths=2.5)
    lc.set_array(0.5 * (power[:-1] + power[1:]))
    lc.set_clim(0.0, max(float(power.max()), 1e-12))
    ax.add_collection(lc)
    fig.colorbar(lc, ax=ax, label="transmit power (W)")
    for kind, nodes, radii, colour in (
            ("eavesdropper", sc.nodes.eavesdroppers, sc.nodes.eavesdropper_uncertainty_m, "tab:red"),
            ("receiver", sc.nodes.receivers, sc.nodes.receiver_uncertainty_m, "tab:blue")):
        for (x, y), r in zip(nodes, np.broadcast_to(np.asarray(radii, dtype=float), (len(nodes),))):
            if r > 0:  # the robust design's uncertainty disk
                ax.add_patch(plt.Circle((x, y), r, facecolor=colour, alpha=0.2, edgecolor=colour, ls="--"))
    draw_nodes(ax, sc, start_end=True, scale=1.6)
    if res.jammer_trajectory_m is not None:
        _draw_jammer(ax, res, JAMMER_COLOUR)
    alone_note = ", transmitter alone" if sc.jammer is not None else ""
    ax.scatter([st.position_m[0]], [st.position_m[1]], marker="*", s=220, color="white", edgecolor="k", zorder=7,
               label=f"quasi-stationary optimum ({st.secrecy_rate_bps_hz:.3f} bps/Hz{alone_note})")
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    title = (f"{res.scheme} ({res.eavesdropper_mode}), T = {res.duration_s:g} s: "
             f"{res.average_secrecy_rate_bps_hz:.4f} bps/Hz")
    if res.no_jammer_average_secrecy_rate_bps_hz is not None:
        title += f"\nwithout the jammer: {res.no_jammer_average_secrecy_rate_bps_hz:.4f} bps/Hz"
    ax.set_title(title)
    if res.jammer_trajectory_m is None:
        ax.legend(loc="upper right", fontsize=8)
    else:  # nine entries: below the map, clear of both flights
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=2, fontsize=8)
    return fig


def _draw_jammer(ax, res, colour: str) -> None:
    """The jammer on the top view: its path (or its point, static) and its start and end, its mean power in the
    legend."""
    power = f"power mean {float(np.mean(res.jammer_power_w)):.3g} W, peak {float(np.max(res.jammer_power_w)):.3g} W"
    if res.jammer_start_m is None:
        q = res.jammer_trajectory_m[0]
        ax.scatter([q[0]], [q[1]], marker="D", s=90, color=colour, edgecolor="k", zorder=7,
                   label=f"static jammer ({power})")
        return
    path = res.full_jammer_trajectory_m()
    ax.plot(path[:, 0], path[:, 1], "-", color="k", lw=4.0, zorder=3, solid_capstyle="round")
    ax.plot(path[:, 0], path[:, 1], "-", color=colour, lw=2.5, zorder=3, solid_capstyle="round",
            label=f"jammer ({power})")
    ax.scatter([res.jammer_start_m[0]], [res.jammer_start_m[1]], marker="o", s=75, facecolor="white",
               edgecolor=colour, linewidths=2.0, zorder=6, label="jammer start")
    ax.scatter([res.jammer_end_m[0]], [res.jammer_end_m[1]], marker="s", s=75, facecolor=colour, edgecolor="k",
               zorder=6, label="jammer end")
