"""The explorer's server without a browser: the service functions, every endpoint over real
HTTP (uvicorn in a thread), stale-edit handling, the cancellable certificate worker, the command's
bad-input errors, and a fuzz campaign of random and malformed payloads against every endpoint.
"""

from __future__ import annotations

import copy
import http.client
import json
import os
import socket
import subprocess
import sys
import threading
import time
import urllib.parse

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import run_cli

from uav_secrecy import load_scenario
from uav_secrecy.cli import main as cli_main
from uav_secrecy.explore import service
from uav_secrecy.mobile import solve_mobile as _solve_mobile
from uav_secrecy.explore.service import LIVE_INIT
from uav_secrecy.scenario import Scenario, ScenarioError
from uav_secrecy.static import solve_static


def solve_mobile(scenario, **kwargs):
    """``solve_mobile`` as the explorer calls it (the paper's fly-hover-fly start, ``service.LIVE_INIT``)."""
    return _solve_mobile(scenario, init=LIVE_INIT, **kwargs)

uvicorn = pytest.importorskip("uvicorn", reason="pip install uvicorn starlette (the explorer's dependencies)")


# --------------------------------------------------------------------------- #
# A real server in a background thread
# --------------------------------------------------------------------------- #
class LiveServer:
    def __init__(self, scenario: Scenario, **app_kwargs):
        from uav_secrecy.explore.server import create_app

        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(64)
        self.port = self.sock.getsockname()[1]
        self.server = uvicorn.Server(uvicorn.Config(create_app(scenario, **app_kwargs), log_level="warning",
                                                    access_log=False, lifespan="on"))
        self.thread = threading.Thread(target=self.server.run, kwargs={"sockets": [self.sock]}, daemon=True)
        self.thread.start()
        for _ in range(1200):
            if self.server.started:
                break
            time.sleep(0.05)
        assert self.server.started, "the explorer server did not start"

    def request(self, method: str, path: str, body: bytes | str | None = None, headers=None, timeout: float = 120):
        conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=timeout)
        try:
            if isinstance(body, str):
                body = body.encode("utf-8")
            conn.request(method, path, body=body, headers=headers or {"Content-Type": "application/json"})
            resp = conn.getresponse()
            return resp.status, dict(resp.getheaders()), resp.read()
        finally:
            conn.close()

    def post(self, path: str, payload) -> tuple[int, dict]:
        status, _, data = self.request("POST", path, json.dumps(payload))
        return status, json.loads(data)

    def close(self):
        self.server.should_exit = True
        self.thread.join(30)
        self.sock.close()


@pytest.fixture(scope="module")
def live(paper):
    srv = LiveServer(paper, bound_seconds=0.05)
    yield srv
    srv.close()


def base_body(paper, **extra):
    return {"client": "t", "edit": 0, "name": "paper", "scenario": paper.to_dict(),
            "overrides": {}, "scheme": "proposed", **extra}


_EDIT = iter(range(1, 10 ** 9))


def fresh(body: dict) -> dict:
    """A copy of ``body`` with a new (larger) edit id, so it is never stale."""
    b = copy.deepcopy(body)
    b["edit"] = next(_EDIT) * 1000
    return b


# --------------------------------------------------------------------------- #
# Service functions
# --------------------------------------------------------------------------- #
@pytest.mark.parametrize("overrides, cli_args", [
    ({"mission.duration_s": 41.3}, ["--duration", "41.3"]),
    ({"mission.duration_s": -5}, ["--duration", "-5"]),
    ({"nodes.eavesdropper_mode": "sometimes"}, None),
    ({"mission.average_power_dbm": 40}, None),
    ({"mission.slot_s": "abc"}, None),
])
def test_bad_controls_get_the_cli_message(paper, overrides, cli_args):
    with pytest.raises(ScenarioError) as err:
        service.parse_request(base_body(paper, overrides=overrides))
    message = str(err.value)
    assert "\n" not in message and message.split(":")[0] == next(iter(overrides))
    with pytest.raises(ScenarioError) as lib:  # the library (and so the CLI) says exactly the same
        paper.with_overrides(overrides)
    assert str(lib.value) == message
    if cli_args:
        proc = run_cli("mobile", "paper", "--no-bound", *cli_args)
        assert proc.returncode == 2 and proc.stderr.strip() == f"error: {message}"


def test_solve_payload_is_solve_mobile(paper):
    out = service.solve_payload(service.parse_request(base_body(paper)))
    assert out["status"] == "ok"
    for scheme in service.SCHEMES:
        ref = solve_mobile(paper, scheme=scheme, fixed_altitude_m=service.FIXED_ALTITUDE_M)
        assert out["rates"][scheme] == ref.average_secrecy_rate_bps_hz
    ref = solve_mobile(paper).to_dict()
    assert out["plan"]["average_secrecy_rate_bps_hz"] == ref["average_secrecy_rate_bps_hz"]
    assert np.array_equal(out["plan"]["trajectory_m"], ref["trajectory_m"])
    assert set(out["plan"]) == set(ref)


def test_robust_control(paper):
    body = base_body(paper, overrides={"nodes.eavesdropper_uncertainty_m": [10, 30]})
    out = service.solve_payload(service.parse_request(body))
    robust = paper.with_overrides({"nodes.eavesdropper_uncertainty_m": [10, 30]})
    ref = solve_mobile(robust)
    assert out["plan"]["average_secrecy_rate_bps_hz"] == ref.average_secrecy_rate_bps_hz
    assert out["plan"]["nominal_average_secrecy_rate_bps_hz"] > ref.average_secrecy_rate_bps_hz
    with pytest.raises(ScenarioError) as err:  # one radius per eavesdropper, or one for all
        service.parse_request(base_body(paper, overrides={"nodes.eavesdropper_uncertainty_m": [10]}))
    assert str(err.value).startswith("nodes.eavesdropper_uncertainty_m: has 1 entries but there are 2 eavesdroppers")
    init = service.initial_state(robust)  # the radius travels as a control, not inside the scenario
    assert init["controls"]["nodes.eavesdropper_uncertainty_m"] == [10.0, 30.0]
    assert "eavesdropper_uncertainty_m" not in init["scenario"]["nodes"]


def test_infeasible_duration_names_the_shortest(paper):
    out = service.solve_payload(service.parse_request(base_body(paper, overrides={"mission.duration_s": 20})))
    assert out["status"] == "infeasible" and "plan" not in out
    assert out["shortest_feasible_s"] == 40.5
    proc = run_cli("mobile", "paper", "--no-bound", "--duration", "20")
    assert proc.returncode == 2 and proc.stderr.strip() == f"error: {out['message']}"


def test_heatmap_payload(paper):
    req = service.parse_request(base_body(paper, extent=[-500.0, 500.0, -200.0, 800.0], cells=40))
    out = service.heatmap_payload(req)
    rate = np.array(out["rate_bps_hz"])
    assert rate.shape == (len(out["y_m"]), len(out["x_m"])) == (41, 41)
    assert np.all(rate >= 0) and out["rate_max_bps_hz"] == pytest.approx(rate.max(), abs=1e-5)
    st = solve_static(paper)
    opt = service.static_payload(req)["static"]
    assert opt["secrecy_rate_bps_hz"] == st.secrecy_rate_bps_hz
    assert opt["position_m"] == pytest.approx(list(st.position_m))
    assert rate.max() <= st.secrecy_rate_bps_hz + 1e-4  # the optimum is the best location


def test_channel_model_travels_in_the_scenario(paper):
    """A probabilistic-LoS scenario from the page: the plan, the rates and the heat map are its own."""
    init = service.initial_state(paper)
    assert init["channel_models"]["free-space"] == {}
    assert init["channel_models"]["probabilistic-los"]["environment"][0] == "urban"
    plos = paper.with_overrides({"channel.model": "probabilistic-los", "channel.environment": "dense-urban"})
    req = service.parse_request(base_body(paper, scenario=plos.to_dict()))
    out = service.solve_payload(req)
    ref = solve_mobile(plos)
    assert out["plan"]["average_secrecy_rate_bps_hz"] == ref.average_secrecy_rate_bps_hz
    assert out["plan"]["channel_model"] == "probabilistic-los" and out["plan"]["environment"] == "dense-urban"
    assert out["plan"]["average_secrecy_rate_bps_hz"] != solve_mobile(paper).average_secrecy_rate_bps_hz
    st = solve_static(plos)
    assert service.static_payload(req)["static"]["secrecy_rate_bps_hz"] == st.secrecy_rate_bps_hz
    heat = service.heatmap_payload(service.parse_request(
        base_body(paper, scenario=plos.to_dict(), extent=[-500.0, 500.0, -200.0, 800.0], cells=20)))
    assert st.secrecy_rate_bps_hz - 0.05 <= np.max(heat["rate_bps_hz"]) <= st.secrecy_rate_bps_hz + 1e-4
    with pytest.raises(ScenarioError, match="^channel.environment: "):  # the CLI's one-line message
        bad = plos.to_dict()
        bad["channel"]["environment"] = "moon"
        service.parse_request(base_body(paper, scenario=bad))


# --------------------------------------------------------------------------- #
# The cooperative jammer
# --------------------------------------------------------------------------- #
@pytest.fixture(scope="module")
def paper_jammer():
    return load_scenario("paper-jammer")


def jammer_body(paper, jammer: dict | None, **extra):
    """A request for the paper's scenario with the ``[jammer]`` table ``jammer`` (None: without a jammer)."""
    data = paper.to_dict()
    if jammer is not None:
        data["jammer"] = jammer
    return base_body(paper, scenario=data, **extra)


def test_solve_payload_with_the_jammer(paper_jammer):
    sc = paper_jammer
    out = service.solve_payload(service.parse_request(base_body(sc, name="paper-jammer")))
    assert out["status"] == "ok" and out["schemes"] == list(service.JAMMER_SCHEMES)
    assert set(out["rates"]) == set(service.JAMMER_SCHEMES)
    for scheme in service.JAMMER_SCHEMES:
        assert out["rates"][scheme] == solve_mobile(sc, scheme=scheme).average_secrecy_rate_bps_hz
    ref = solve_mobile(sc)
    n = ref.slots
    assert out["plan"]["average_secrecy_rate_bps_hz"] == ref.average_secrecy_rate_bps_hz >= 0
    jam = out["jammer"]
    path, power = np.array(jam["path_m"]), np.array(jam["power_w"])
    assert path.shape == (n + 2, 3) and power.shape == (n,) and not jam["static"]
    assert path[0].tolist() == list(sc.jammer.start_m) == jam["start_m"]
    assert path[-1].tolist() == list(sc.jammer.end_m) == jam["end_m"]
    assert np.array_equal(path[1:-1], ref.jammer_trajectory_m) and np.array_equal(power, ref.jammer_power_w)
    assert np.all(power >= 0) and np.all(np.array(out["plan"]["secrecy_rate_bps_hz"]) >= 0)
    alone = solve_mobile(sc.without_jammer())  # the rate without the jammer: the proposed design alone
    assert out["no_jammer_rate_bps_hz"] == alone.average_secrecy_rate_bps_hz
    assert out["plan"]["no_jammer_average_secrecy_rate_bps_hz"] == alone.average_secrecy_rate_bps_hz
    assert np.array_equal(out["plan"]["jammer_trajectory_m"], ref.jammer_trajectory_m)
    init = service.initial_state(sc)
    assert init["schemes"] == list(service.JAMMER_SCHEMES) and init["scenario"]["jammer"] == sc.to_dict()["jammer"]
    assert init["single_schemes"] == list(service.SCHEMES) and init["jammer_schemes"] == list(service.JAMMER_SCHEMES)
    x0, x1, y0, y1 = service.view_extent(sc)
    assert all(x0 < p[0] < x1 and y0 < p[1] < y1 for p in (sc.jammer.start_m, sc.jammer.end_m))


def test_add_move_and_remove_the_jammer(paper, paper_jammer):
    """The page adds the default jammer, drags its end, removes it: each request is the scenario the page holds."""
    init = service.initial_state(paper)
    assert init["schemes"] == list(service.SCHEMES)
    added = service.default_jammer(paper)  # the preset's jammer: 20 m from the transmitter's start and end
    assert added == {"start_m": list(paper_jammer.jammer.start_m), "end_m": list(paper_jammer.jammer.end_m)}
    offsets = init["jammer_offsets_m"]
    assert [a + b for a, b in zip(paper.mission.start_m, offsets["start_m"])] == added["start_m"]
    assert [a + b for a, b in zip(paper.mission.end_m, offsets["end_m"])] == added["end_m"]
    req = service.parse_request(jammer_body(paper, added))
    assert req.scenario.jammer.start_m == paper_jammer.jammer.start_m
    out = service.solve_payload(req)
    assert out["plan"]["average_secrecy_rate_bps_hz"] == solve_mobile(paper_jammer).average_secrecy_rate_bps_hz
    moved = {**added, "end_m": [60.0, -150.0, 200.0]}  # a drag keeps the jammer's altitude
    out_moved = service.solve_payload(service.parse_request(jammer_body(paper, moved)))
    sc_moved = Scenario.from_dict({**paper.to_dict(), "jammer": moved}, name="paper")
    assert out_moved["jammer"]["path_m"][-1] == [60.0, -150.0, 200.0] != out["jammer"]["path_m"][-1]
    assert out_moved["plan"]["average_secrecy_rate_bps_hz"] == solve_mobile(sc_moved).average_secrecy_rate_bps_hz
    assert out_moved["jammer"]["path_m"][1:-1] != out["jammer"]["path_m"][1:-1]  # the plan re-optimised
    removed = service.solve_payload(service.parse_request(jammer_body(paper, None)))
    assert removed["schemes"] == list(service.SCHEMES) and "jammer" not in removed
    assert "no_jammer_rate_bps_hz" not in removed and "jammer_trajectory_m" not in removed["plan"]
    assert removed["plan"]["average_secrecy_rate_bps_hz"] == solve_mobile(paper).average_secrecy_rate_bps_hz
    static = service.solve_payload(service.parse_request(jammer_body(paper, {"fixed_m": [0.0, 150.0, 0.0]})))
    path = np.array(static["jammer"]["path_m"])
    assert static["jammer"]["static"] and static["jammer"]["start_m"] is None
    assert static["schemes"] == ["proposed"] == list(service.STATIC_JAMMER_SCHEMES)
    assert path.shape == (paper.mission.num_slots, 3) and np.all(path == [0.0, 150.0, 0.0])


@pytest.mark.parametrize("jammer, scheme, key, start", [
    ({"start_m": [-305.0, 795.0, 200.0], "end_m": [-60.0, -200.0, 200.0]}, "proposed", "jammer.start_m",
     "is 5 m from the transmitter's start"),
    ({"start_m": [-305.0, 780.0, 200.0], "end_m": [-60.0, -200.0, 20.0]}, "proposed", "jammer.end_m",
     "altitude 20 m is outside the jammer's altitude window"),
    ({"start_m": [-305.0, 780.0, 200.0], "end_m": "here"}, "proposed", "jammer.end_m", "expected [x, y, z]"),
    ({"start_m": [-305.0, 780.0, 200.0]}, "proposed", "jammer.end_m", "missing"),
    ({"start_m": [-305.0, 780.0, 200.0], "end_m": [-60.0, -200.0, 200.0], "fixed_m": [0, 0, 0]}, "proposed",
     "jammer.start_m", "a static jammer"),
    ({"start_m": [-305.0, 780.0, 200.0], "end_m": [-60.0, -200.0, 200.0], "loud": True}, "proposed", "jammer.loud",
     ""),
    ({"start_m": [-305.0, 780.0, 200.0], "end_m": [-60.0, -200.0, 200.0]}, "2d", "scheme",
     "'2d' is a single-UAV scheme; with the jammer choose one of 'proposed', 'jammer-hover', 'jammer-straight'"),
    (None, "jammer-hover", "scheme", "'jammer-hover' needs a jammer"),
    ({"fixed_m": [0.0, 150.0, 0.0]}, "jammer-straight", "scheme", "'jammer-straight' moves the jammer; a static jammer"),
])
def test_bad_jammer_input_is_one_line(paper, jammer, scheme, key, start):
    with pytest.raises(ScenarioError) as err:
        service.parse_request(jammer_body(paper, jammer, scheme=scheme))
    message = str(err.value)
    assert "\n" not in message and message.startswith(f"{key}: {start}"), message


def test_a_jammer_too_far_away_is_one_line(paper):
    far = {"start_m": [-305.0, 780.0, 200.0], "end_m": [900.0, -900.0, 200.0]}
    with pytest.raises(ScenarioError) as err:
        service.solve_payload(service.parse_request(jammer_body(paper, far)))
    assert "\n" not in str(err.value) and str(err.value).startswith("jammer.start_m: the jammer cannot fly from")


def test_jammer_endpoints(live, paper, paper_jammer):
    body = base_body(paper_jammer, name="paper-jammer")
    status, out = live.post("/api/solve", fresh(body))
    assert status == 200 and out["status"] == "ok" and out["schemes"] == list(service.JAMMER_SCHEMES)
    status, out = live.post("/api/bound", fresh(body))  # the certificate refuses, as `uav-secrecy bound` does
    assert status == 200 and out["status"] == "unavailable" and out["message"] == service.NO_JAMMING_CERTIFICATE
    assert service.bound_payload(paper_jammer.to_dict(), "paper-jammer", "proposed", 7)["status"] == "unavailable"
    status, out = live.post("/api/static", fresh(body))  # the quasi-stationary view: the transmitter alone
    assert status == 200 and out["static"]["secrecy_rate_bps_hz"] == solve_static(paper).secrecy_rate_bps_hz
    status, heat = live.post("/api/heatmap", fresh({**body, "cells": 20}))
    _, heat_alone = live.post("/api/heatmap", fresh(base_body(paper, cells=20)))
    assert status == 200 and heat["rate_bps_hz"] == heat_alone["rate_bps_hz"]
    bad = fresh(jammer_body(paper, {"start_m": [-305.0, 795.0, 200.0], "end_m": [-60.0, -200.0, 200.0]}))
    status, out = live.post("/api/solve", bad)
    assert status == 400 and out["error"].startswith("jammer.start_m: is 5 m from the transmitter's start")
    state = urllib.parse.quote(json.dumps(body))
    status, headers, data = live.request("GET", f"/api/plan.json?state={state}")
    plan = json.loads(data)
    ref = solve_mobile(paper_jammer)
    assert status == 200 and 'filename="paper-jammer-proposed-plan.json"' in headers["content-disposition"]
    assert np.array_equal(plan["jammer_trajectory_m"], ref.jammer_trajectory_m)
    assert plan["no_jammer_average_secrecy_rate_bps_hz"] == ref.no_jammer_average_secrecy_rate_bps_hz
    status, _, data = live.request("GET", f"/api/scenario.toml?state={state}")
    assert status == 200 and "[jammer]" in data.decode()
    for which in ("plan", "map"):
        status, headers, png = live.request("POST", "/api/figure.png", json.dumps({**body, "which": which}))
        assert status == 200 and headers["content-type"] == "image/png" and png[:8] == b"\x89PNG\r\n\x1a\n"


def test_top_view_figure_draws_the_jammer(paper_jammer):
    import matplotlib.pyplot as plt

    from uav_secrecy.plotting import JAMMER_COLOUR

    req = service.parse_request(base_body(paper_jammer, which="map"))
    res = solve_mobile(paper_jammer)
    fig = service._top_view_figure(req, res)
    try:
        ax = fig.axes[0]
        jammer = [ln for ln in ax.get_lines() if ln.get_color() == JAMMER_COLOUR]
        assert jammer and np.array_equal(jammer[0].get_xydata(), res.full_jammer_trajectory_m()[:, :2])
        labels = ax.get_legend_handles_labels()[1]
        assert any(label.startswith("jammer (power mean") for label in labels) and "jammer end" in labels
        assert "without the jammer" in ax.get_title()
    finally:
        plt.close(fig)


def test_request_limits(paper):
    with pytest.raises(ScenarioError, match="mission.slot_s: 4000 slots is too many"):
        service.parse_request(base_body(paper, overrides={"mission.slot_s": 0.0125}))
    with pytest.raises(ScenarioError, match="^cells:"):
        service.parse_request(base_body(paper, cells=5000))
    with pytest.raises(ScenarioError, match="^extent:"):
        service.parse_request(base_body(paper, extent=[1, 0, 0, 1]))
    with pytest.raises(ScenarioError, match="^bogus: unknown request field"):
        service.parse_request(base_body(paper, bogus=1))
    with pytest.raises(ScenarioError, match="^mission.max_speed_mps: not an explorer control"):
        service.parse_request(base_body(paper, overrides={"mission.max_speed_mps": 3}))


@settings(max_examples=300, deadline=None, derandomize=True)
@given(data=st.data())
def test_parse_request_raises_only_scenario_errors(paper, data):
    """Property: any JSON value or mutated request either validates or raises ScenarioError (one line)."""
    jammer = load_scenario("paper-jammer")
    body = data.draw(st.one_of(json_values, mutated_bodies(base_body(paper, extent=[0.0, 1.0, 0.0, 1.0])),
                               mutated_bodies(base_body(jammer, extent=[0.0, 1.0, 0.0, 1.0]))))
    try:
        req = service.parse_request(body)
    except ScenarioError as exc:
        assert "\n" not in str(exc) and str(exc)
        return
    assert req.scheme in service.schemes_for(req.scenario) and req.scenario.mission.num_slots <= service.MAX_SLOTS
    assert Scenario.from_dict(req.scenario.to_dict(), name=req.scenario.name) == req.scenario


# --------------------------------------------------------------------------- #
# Endpoints
# --------------------------------------------------------------------------- #
def test_page_and_static_files(live):
    status, headers, html = live.request("GET", "/")
    assert status == 200 and b"/static/app.js" in html and headers["content-type"].startswith("text/html")
    for path in ("/static/app.js", "/static/style.css"):
        status, _, data = live.request("GET", path)
        assert status == 200 and len(data) > 100
    assert b"http://" not in live.request("GET", "/static/app.js")[2].replace(b"http://www.w3.org/2000/svg", b"")


def test_initial_and_solve(live, paper):
    status, _, data = live.request("GET", "/api/initial")
    init = json.loads(data)
    assert status == 200 and Scenario.from_dict(init["scenario"], name=init["name"]) == paper
    status, out = live.post("/api/solve", fresh(base_body(paper)))
    assert status == 200 and out["status"] == "ok"
    assert out["plan"]["average_secrecy_rate_bps_hz"] == solve_mobile(paper).average_secrecy_rate_bps_hz


def test_bad_input_is_400_with_the_one_line(live, paper):
    status, out = live.post("/api/solve", fresh(base_body(paper, overrides={"mission.duration_s": 41.3})))
    assert status == 400
    assert out == {"error": "mission.duration_s: 41.3 s is not a multiple of mission.slot_s = 0.5 s; use e.g. 41 or 41.5"}
    status, _, data = live.request("POST", "/api/solve", b"{not json")
    assert status == 400 and json.loads(data)["error"].startswith("request body is not valid JSON")
    status, _, data = live.request("POST", "/api/solve", b"x" * (service_limit() + 10))
    assert status == 413


def service_limit() -> int:
    from uav_secrecy.explore.server import MAX_BODY_BYTES

    return MAX_BODY_BYTES


def test_stale_edits_are_skipped(live, paper):
    body = base_body(paper, client="stale-test")
    body["edit"] = 50
    assert live.post("/api/solve", body)[1]["status"] == "ok"
    body["edit"] = 49
    for path in ("/api/solve", "/api/heatmap", "/api/static", "/api/bound"):
        status, out = live.post(path, body)
        assert status == 200 and out == {"edit": 49, "status": "stale"}


def test_heatmap_and_bound_endpoints(live, paper):
    status, out = live.post("/api/heatmap", fresh(base_body(paper, cells=20)))
    assert status == 200 and np.array(out["rate_bps_hz"]).ndim == 2
    status, out = live.post("/api/static", fresh(base_body(paper)))
    assert status == 200 and out["static"]["secrecy_rate_bps_hz"] == solve_static(paper).secrecy_rate_bps_hz
    status, out = live.post("/api/bound", fresh(base_body(paper)))
    assert status == 200 and out["status"] == "ok"
    assert out["upper_bound_bps_hz"] >= out["plan_rate_bps_hz"] * (1 - 1e-9)
    assert out["plan_rate_bps_hz"] == solve_mobile(paper).average_secrecy_rate_bps_hz


def test_downloads(live, paper, tmp_path):
    body = base_body(paper, overrides={"mission.duration_s": 45, "nodes.eavesdropper_mode": "colluding"})
    state = urllib.parse.quote(json.dumps(body))
    status, headers, data = live.request("GET", f"/api/scenario.toml?state={state}")
    assert status == 200 and 'filename="paper.toml"' in headers["content-disposition"]
    path = tmp_path / "paper.toml"
    path.write_bytes(data)
    loaded = load_scenario(path)
    assert loaded.to_dict() == paper.with_overrides({"mission.duration_s": 45, "nodes.eavesdropper_mode": "colluding"}).to_dict()
    assert run_cli("show", str(path)).returncode == 0
    status, _, data = live.request("GET", f"/api/plan.json?state={state}")
    ref = solve_mobile(loaded).to_dict()
    got, want = json.loads(data), json.loads(json.dumps(ref))
    assert status == 200 and set(got) == set(want)
    assert {k: v for k, v in got.items() if not k.endswith("time_s")} == \
        {k: v for k, v in want.items() if not k.endswith("time_s")}  # all but the timings
    for which in ("plan", "map"):
        status, headers, png = live.request("POST", "/api/figure.png", json.dumps({**body, "which": which}))
        assert status == 200 and headers["content-type"] == "image/png" and png[:8] == b"\x89PNG\r\n\x1a\n"


# --------------------------------------------------------------------------- #
# The certificate worker: cancelling ends the process
# --------------------------------------------------------------------------- #
def test_bound_runner_cancel_ends_the_running_job(paper):
    from uav_secrecy.explore.bound_worker import BoundRunner

    runner = BoundRunner()
    try:
        job = {"scenario_dict": paper.to_dict(), "name": "paper", "scheme": "proposed", "edit": 1}
        quick = runner.run({**job, "seconds": 0.05})
        assert quick["status"] == "ok" and quick["edit"] == 1
        result: dict = {}
        worker = threading.Thread(target=lambda: result.setdefault("r", runner.run({**job, "edit": 2, "seconds": 600})))
        worker.start()
        old = runner.active_process
        for _ in range(600):  # wait until the job is in the worker
            if runner._busy_token is not None:
                break
            time.sleep(0.05)
        time.sleep(0.5)
        runner.cancel()
        worker.join(60)
        assert not worker.is_alive() and result["r"] is None
        for _ in range(1200):  # the runner's reaper thread joins it; poll rather than join a second time
            if not old.is_alive():
                break
            time.sleep(0.05)
        assert not old.is_alive() and runner.active_process is not old
        again = runner.run({**job, "edit": 3, "seconds": 0.05})  # the fresh worker answers
        assert again["status"] == "ok" and again["edit"] == 3
    finally:
        runner.close()


# --------------------------------------------------------------------------- #
# The command
# --------------------------------------------------------------------------- #
def _children(pid: int) -> list[int]:
    """Processes whose parent is ``pid`` (from /proc)."""
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as fh:
                    fields = fh.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(entry))
    return out


def _cpu_ticks(pid: int) -> int:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
        return int(fields[11]) + int(fields[12])
    except OSError:
        return -1


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return not fh.read().rsplit(")", 1)[1].split()[0] == "Z"
    except OSError:
        return False


@pytest.mark.parametrize("when", ["starting", "idle", "certifying"])
def test_ctrl_c_stops_the_explorer_cleanly(paper, when):
    """Issue #29 item 3: Ctrl-C in a terminal printed the certificate workers' KeyboardInterrupt tracebacks and
    exited 0. Now: no traceback, status 130, no worker left behind -- at start-up, idle and while certifying."""
    import signal
    import urllib.request

    from conftest import console_script

    proc = subprocess.Popen([*console_script(), "explore", "--no-browser", "--port", "0"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        url = proc.stdout.readline().split(" on ", 1)[1].split(" ", 1)[0]
        body = json.dumps(base_body(paper, edit=1)).encode()

        def bound() -> None:
            req = urllib.request.Request(url + "api/bound", body, {"Content-Type": "application/json"})
            try:
                urllib.request.urlopen(req, timeout=300).read()
            except OSError:
                pass  # the server went away: that is the point

        if when in ("idle", "certifying"):
            bound()  # a certificate completed: both workers are up
        if when == "certifying":
            body = json.dumps(base_body(paper, edit=2, overrides={"mission.duration_s": 60.0})).encode()
            before = {pid: _cpu_ticks(pid) for pid in _children(proc.pid)}
            pending = threading.Thread(target=bound, daemon=True)
            pending.start()
            deadline = time.monotonic() + 120  # event: a worker process is computing
            while time.monotonic() < deadline and not any(
                    _cpu_ticks(pid) > ticks + 5 for pid, ticks in before.items()):
                time.sleep(0.05)
            assert pending.is_alive(), "the certificate finished before the Ctrl-C"
        workers = _children(proc.pid)
        t0 = time.monotonic()
        os.killpg(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=120)
        took = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
    assert proc.returncode == 130, (proc.returncode, err)
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    # the kernel-compile notice is not an error: a loaded machine takes over its 1 s threshold to load the cache
    err = "\n".join(line for line in err.splitlines() if not line.startswith("uav-secrecy: compiling kernels"))
    assert out.strip().endswith("explorer stopped") and err.strip() == "", (out, err)
    assert took < 30, took  # about 0.3 s here
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and any(_alive(pid) for pid in workers):
        time.sleep(0.1)
    assert not [pid for pid in workers if _alive(pid)], workers


def test_command_bad_input_is_one_line(tmp_path, capsys):
    busy = socket.socket()
    busy.bind(("127.0.0.1", 0))
    busy.listen(1)
    port = busy.getsockname()[1]
    try:
        cases = [
            (["explore", "paper", "--port", str(port), "--no-browser"], f"error: --port: port {port} on 127.0.0.1 is already in use"),
            (["explore", "paper", "--host", "no.such.host.invalid", "--no-browser"], "error: --host: cannot resolve"),
            (["explore", "nosuchpreset", "--no-browser"], "error: unknown preset or missing file 'nosuchpreset'"),
            (["explore", "paper", "--port", "70000"], "error: Invalid value for '--port'"),
        ]
        no_mission = tmp_path / "static_only.toml"
        no_mission.write_text(load_scenario("paper").to_toml().split("[mission]")[0])
        cases.append((["explore", str(no_mission), "--no-browser"], "error: mission: the scenario has no [mission] table"))
        for argv, expected in cases:
            assert cli_main(argv) == 2, argv
            err = capsys.readouterr().err
            assert err.startswith(expected) and err.count("\n") == 1, err
    finally:
        busy.close()


def test_help_does_not_import_the_web_framework():
    code = ("import sys; from uav_secrecy.cli import main; main(['--help']) if False else None; "
            "import uav_secrecy.cli; print('starlette' in sys.modules or 'uvicorn' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
    proc = run_cli("explore", "--help")
    assert proc.returncode == 0 and "--no-browser" in proc.stdout and "--port" in proc.stdout


# --------------------------------------------------------------------------- #
# Fuzz: random and malformed payloads to every endpoint
# --------------------------------------------------------------------------- #
ENDPOINTS = ["/api/solve", "/api/heatmap", "/api/static", "/api/bound", "/api/scenario.toml", "/api/plan.json",
             "/api/figure.png"]
json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-10 ** 20, 10 ** 20) | st.floats(allow_nan=False) | st.text(max_size=20),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=12), inner, max_size=4),
    max_leaves=12)


def _leaf_paths(obj, prefix=()):
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _leaf_paths(v, prefix + (k,))
    elif isinstance(obj, list) and obj:
        for i, v in enumerate(obj):
            yield from _leaf_paths(v, prefix + (i,))
    yield prefix


@st.composite
def mutated_bodies(draw, template):
    body = copy.deepcopy(template)
    paths = [p for p in _leaf_paths(body) if p]
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(paths))
        parent = body
        try:
            for key in path[:-1]:
                parent = parent[key]
            if draw(st.booleans()) and isinstance(parent, dict):
                parent.pop(path[-1], None)
            else:
                parent[path[-1]] = draw(json_values)
        except (KeyError, IndexError, TypeError):
            pass
    return body


def check_response(status: int, headers: dict, data: bytes) -> None:
    assert status in (200, 400, 404, 405, 413), (status, data[:300])
    assert b"Traceback" not in data and b'File "' not in data
    if status != 200 and headers.get("content-type", "").startswith("application/json"):
        err = json.loads(data)["error"]
        assert isinstance(err, str) and "\n" not in err and len(err) <= 300


def still_serving(live, paper) -> None:
    status, out = live.post("/api/solve", fresh(base_body(paper, client="fuzz-check")))
    assert status == 200 and out["status"] == "ok"


FUZZ = settings(max_examples=40, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


@FUZZ
@given(path=st.sampled_from(ENDPOINTS), raw=st.binary(max_size=200))
def test_fuzz_raw_bytes(live, paper, path, raw):
    check_response(*live.request("POST", path, raw))
    still_serving(live, paper)


@FUZZ
@given(path=st.sampled_from(ENDPOINTS), value=json_values)
def test_fuzz_random_json(live, paper, path, value):
    check_response(*live.request("POST", path, json.dumps(value)))
    check_response(*live.request("GET", f"{path}?state={urllib.parse.quote(json.dumps(value))}"))
    still_serving(live, paper)


@settings(max_examples=80, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_fuzz_mutated_requests(live, paper, data):
    path = data.draw(st.sampled_from(ENDPOINTS[:6]))  # the figure (matplotlib, ~1 s) has its own cases
    body = data.draw(mutated_bodies(base_body(paper, client="fuzz", extent=[-600.0, 600.0, -300.0, 900.0], cells=20)))
    if isinstance(body, dict) and body.get("client") == "fuzz":
        body["client"] = f"fuzz{next(_EDIT)}"  # a new page each time: never skipped as stale
    check_response(*live.request("POST", path, json.dumps(body)))
    still_serving(live, paper)


def test_fuzz_http_level_garbage_and_recovery(live, paper):
    check_response(*live.request("GET", "/api/plan.json"))                       # no state
    check_response(*live.request("GET", "/api/plan.json?state=%ZZ%00"))          # bad escapes
    check_response(*live.request("GET", "/api/solve"))                           # wrong method
    check_response(*live.request("POST", "/api/nothing", b"{}"))                 # unknown path
    check_response(*live.request("POST", "/api/solve", b'{"scenario": NaN}'))   # non-JSON constant
    check_response(*live.request("POST", "/api/solve", b"[" * 100000))          # deep nesting
    check_response(*live.request("POST", "/api/solve", b"{}", headers={"Content-Length": "abc"}))
    with socket.create_connection(("127.0.0.1", live.port), timeout=10) as s:  # a broken HTTP request
        s.sendall(b"\x00\xff garbage\r\n\r\n")
        s.recv(1000)
    with socket.create_connection(("127.0.0.1", live.port), timeout=10) as s:  # a client that gives up
        s.sendall(b"POST /api/solve HTTP/1.1\r\nHost: x\r\nContent-Length: 5000\r\n\r\n{\"scen")
    still_serving(live, paper)
