"""The explorer in a real browser: Playwright for Python driving Debian's Chromium against
``uav-secrecy explore`` started as a user would (a subprocess on a free port).

Checks the displayed average secrecy rate against ``solve_mobile``, drags an eavesdropper and checks the
new optimum, adds and removes nodes, switches the mode, refuses an infeasible and an invalid duration
with the CLI's messages, downloads the scenario TOML and reloads it with ``load_scenario``, waits for the
certificate, and measures edit-to-screen latency; adds the cooperative jammer with its button, drags its end
and removes it again. Artifacts (screenshot, latency JSON) go to
``$UAV_SECRECY_TEST_ARTIFACTS`` or to ``explorer-artifacts/`` in pytest's temporary directory.

Needs Chromium at /usr/bin/chromium (``apt-get update && apt-get install -y chromium``) and the
``playwright`` Python package (in the ``test`` extra); without them the test is skipped, saying so.
"""

from __future__ import annotations

import json
import os
import queue
import re
import shutil
import signal
import statistics
import subprocess
import threading
from pathlib import Path

import pytest

from conftest import console_script, run_cli

from uav_secrecy import load_scenario
from uav_secrecy.mobile import solve_mobile as _solve_mobile
from uav_secrecy.explore.service import LIVE_INIT, SCHEMES
from uav_secrecy.scenario import Scenario
from uav_secrecy.static import solve_static


def solve_mobile(scenario, **kwargs):
    """``solve_mobile`` as the explorer calls it (the paper's fly-hover-fly start, ``service.LIVE_INIT``)."""
    return _solve_mobile(scenario, init=LIVE_INIT, **kwargs)

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]
INSTALL_HINT = ("install it with `apt-get update && apt-get install -y chromium` (as root) and "
                "`pip install playwright` (in the test extra); .ci/run does both")
WAIT_MS = 120_000  # generous: the machine may be busy; the test waits for events, never for a clock
CERTIFICATE_WAIT_MS = 300_000  # the bound runs at low priority: on a crowded machine it gets little CPU


def _chromium_or_skip():
    if not (os.path.exists(CHROMIUM) and os.access(CHROMIUM, os.X_OK)):
        pytest.skip(f"browser test skipped: Chromium not found at {CHROMIUM}; {INSTALL_HINT}")
    try:
        from playwright.sync_api import sync_playwright  # noqa: F401
    except ImportError:
        pytest.skip(f"browser test skipped: the playwright package is missing; {INSTALL_HINT}")


@pytest.fixture(scope="module")
def artifacts(tmp_path_factory) -> Path:
    path = Path(os.environ.get("UAV_SECRECY_TEST_ARTIFACTS") or tmp_path_factory.mktemp("explorer-artifacts"))
    path.mkdir(parents=True, exist_ok=True)
    return path


@pytest.fixture(scope="module")
def explorer_url():
    _chromium_or_skip()
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([*console_script(), "explore", "paper", "--port", "0", "--no-browser"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=lambda: [lines.put(line) for line in proc.stdout], daemon=True).start()
    try:
        line = lines.get(timeout=120)
    except queue.Empty:
        proc.kill()
        pytest.fail(f"uav-secrecy explore printed no URL; stderr: {proc.stderr.read()[:500]}")
    match = re.search(r"(http://127\.0\.0\.1:\d+/)", line)
    assert match, line
    yield match.group(1)
    proc.send_signal(signal.SIGINT)  # Ctrl+C: the server stops cleanly (status 130, as an interrupt)
    try:
        assert proc.wait(timeout=60) == 130
    finally:
        if proc.poll() is None:
            proc.kill()


@pytest.fixture(scope="module")
def page(explorer_url):
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        context = browser.new_context(viewport={"width": 1280, "height": 1000}, accept_downloads=True)
        pg = context.new_page()
        errors: list[str] = []
        pg.on("pageerror", lambda exc: errors.append(str(exc)))
        pg.goto(explorer_url)
        yield pg
        browser.close()
    assert not errors, errors


def settle(pg) -> int:
    """Wait until the plan, the numbers and the heat map on screen belong to the newest edit."""
    pg.wait_for_function("() => { const E = window.explorer; return E && E.edit > 0 && E.solveEdit === E.edit"
                         " && E.heatKey === heatKeyNow() && E.statKey === staticKeyNow(); }", timeout=WAIT_MS)
    return pg.evaluate("window.explorer.edit")


def page_scenario(pg) -> Scenario:
    state = pg.evaluate("({scenario: window.explorer.scenario, controls: window.explorer.controls})")
    return Scenario.from_dict(state["scenario"]).with_overrides(state["controls"])


def shown_rate(pg) -> float:
    edit = pg.evaluate("window.explorer.edit")
    assert pg.get_attribute("#avg-rate", "data-edit") == str(edit)
    return float(pg.get_attribute("#avg-rate", "data-value"))


def wait_for_certificate(pg) -> None:
    try:
        pg.wait_for_selector("#bound[data-state=ok]", timeout=CERTIFICATE_WAIT_MS)
    except Exception:
        state = pg.evaluate("({edit: window.explorer.edit, solveEdit: window.explorer.solveEdit, "
                            "boundState: window.explorer.boundState, boundEdit: window.explorer.boundEdit, "
                            "boundError: window.explorer.boundError || null})")
        pytest.fail(f"the certificate did not land: {state}")


def set_field(pg, selector: str, value: str) -> None:
    pg.fill(selector, value)
    pg.press(selector, "Enter")
    # the invariant: right after an edit, the old plan is either replaced or marked as out of date
    assert pg.evaluate("() => { const E = window.explorer; return E.solveEdit === E.edit ||"
                       " document.getElementById('traj-layer').classList.contains('stale'); }")


def cli_error(proc) -> str:
    """The command's ``error: ...`` line (without the kernel-compile notice a slow cache load prints first)."""
    lines = [line for line in proc.stderr.splitlines() if not line.startswith("uav-secrecy: compiling kernels")]
    return "\n".join(lines).strip()


def drag_node(pg, selector: str, dx: float, dy: float, steps: int = 12) -> None:
    box = pg.locator(selector).bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    pg.mouse.move(x, y)
    pg.mouse.down()
    pg.mouse.move(x + dx, y + dy, steps=steps)
    pg.mouse.up()


def test_explorer_in_the_browser(page, artifacts, tmp_path):
    pg = page
    paper = load_scenario("paper")

    # 1. the page shows solve_mobile's optimum on the preset
    settle(pg)
    ref = solve_mobile(paper)
    assert shown_rate(pg) == ref.average_secrecy_rate_bps_hz
    assert pg.inner_text("#avg-rate") == f"{ref.average_secrecy_rate_bps_hz:.4f}"
    for scheme in ("2d", "fhf-adaptive", "fhf-constant"):
        want = solve_mobile(paper, scheme=scheme).average_secrecy_rate_bps_hz
        assert pg.inner_text(f'#rates td[data-scheme="{scheme}"]') == f"{want:.4f}"
    assert pg.locator("#traj-layer line").count() == ref.slots + 1
    wait_for_certificate(pg)  # the certificate lands
    assert re.search(r"within \d+\.\d\d %", pg.inner_text("#bound-text"))
    # the budget says what it is (item 9 of issue #29: "budget 2.5 s" took 8-15 s under load)
    assert re.search(r"fixed budget of [\d.e+]+ cell operations, 2\.5 s at the reference speed: the same bound on "
                     r"any machine; it took \d+\.\d s here", pg.inner_text("#bound-text")), pg.inner_text("#bound-text")
    pg.screenshot(path=str(artifacts / "explorer.png"), full_page=True)

    # 2. drag an eavesdropper towards the receivers: the plan and the number move to the new optimum
    before_traj = pg.evaluate("window.explorer.solve.plan.trajectory_m")
    drag_node(pg, '.node.eavesdroppers[data-index="0"]', 30, -60)
    settle(pg)
    sc = page_scenario(pg)
    moved = sc.nodes.eavesdroppers[0]
    assert moved[1] > paper.nodes.eavesdroppers[0][1] + 20  # towards the receivers at y = 300 m
    new = solve_mobile(sc)
    assert shown_rate(pg) == new.average_secrecy_rate_bps_hz != ref.average_secrecy_rate_bps_hz
    shown_traj = pg.evaluate("window.explorer.solve.plan.trajectory_m")
    assert shown_traj == new.trajectory_m.tolist() != before_traj

    # 3. add an eavesdropper with the tool, then remove it by double-click; switch the mode
    pg.check('input[name="tool"][value="add-eavesdroppers"]')
    box = pg.locator("#map").bounding_box()
    pg.mouse.click(box["x"] + box["width"] * 0.75, box["y"] + box["height"] * 0.35)
    settle(pg)
    assert len(page_scenario(pg).nodes.eavesdroppers) == 3
    assert shown_rate(pg) == solve_mobile(page_scenario(pg)).average_secrecy_rate_bps_hz
    pg.check('input[name="tool"][value="move"]')
    pg.dblclick('.node.eavesdroppers[data-index="2"]')
    settle(pg)
    assert len(page_scenario(pg).nodes.eavesdroppers) == 2
    edit = pg.evaluate("window.explorer.edit")
    pg.check('input[name="tool"][value="remove"]')
    pg.click(".node.start")  # refused: the start can be dragged, not removed; the plan stays current
    assert pg.get_attribute("#message", "data-kind") == "notice"
    assert pg.inner_text("#message").startswith("error: mission.start_m: the start point cannot be removed")
    assert pg.evaluate("window.explorer.edit") == edit and pg.locator("#traj-layer.stale").count() == 0
    pg.check('input[name="tool"][value="move"]')
    pg.select_option("#mode", "colluding")
    settle(pg)
    assert page_scenario(pg).nodes.eavesdropper_mode == "colluding"
    assert shown_rate(pg) == solve_mobile(page_scenario(pg)).average_secrecy_rate_bps_hz
    # 3b. the channel model: probabilistic LoS offers its environments; back to free space drops its keys
    pg.select_option("#channel", "probabilistic-los")
    settle(pg)
    assert pg.input_value("#channel-environment") == "urban"
    pg.select_option("#channel-environment", "dense-urban")
    settle(pg)
    sc = page_scenario(pg)
    assert sc.channel.model == "probabilistic-los" and dict(sc.channel.options)["environment"] == "dense-urban"
    assert shown_rate(pg) == solve_mobile(sc).average_secrecy_rate_bps_hz
    assert pg.inner_text("#static-text").startswith(f"{solve_static(sc).secrecy_rate_bps_hz:.4f} bps/Hz")
    pg.screenshot(path=str(artifacts / "explorer-plos.png"), full_page=True)
    pg.select_option("#channel", "free-space")
    settle(pg)
    assert pg.locator("#channel-environment").count() == 0
    assert page_scenario(pg).channel == paper.channel
    assert shown_rate(pg) == solve_mobile(page_scenario(pg)).average_secrecy_rate_bps_hz

    # 4. invalid and infeasible durations are refused with the CLI's one-line messages
    cli = run_cli("mobile", "paper", "--no-bound", "--duration", "41.3")
    set_field(pg, "#duration", "41.3")
    pg.wait_for_selector("#message[data-kind=error]", timeout=WAIT_MS)
    assert pg.inner_text("#message") == cli_error(cli)
    assert pg.locator("#traj-layer line").count() == 0  # the old plan is not shown as current
    cli = run_cli("mobile", "paper", "--no-bound", "--duration", "20")
    set_field(pg, "#duration", "20")
    pg.wait_for_selector("#message[data-kind=infeasible]", timeout=WAIT_MS)
    assert pg.inner_text("#message").startswith(cli_error(cli))
    assert "40.5 s" in pg.inner_text("#message")
    # issue #29 item 9: the reason in place of the number (not "infeasible bps/Hz"), a status that says so (not
    # "up to date"), and no certificate pending for a plan that does not exist
    assert pg.inner_text("#avg-rate") == cli_error(cli).removeprefix("error: ") and \
        pg.locator("#avg-unit").is_hidden()
    assert pg.inner_text("#status") == "no feasible plan: T is too short"
    assert pg.get_attribute("#bound", "data-state") == "infeasible", pg.inner_text("#bound-text")
    assert pg.inner_text("#bound-text") == "not computed: there is no feasible plan to certify"
    assert pg.locator("#traj-layer line").count() == 0  # no plan, the shortest feasible duration instead
    pg.click("#use-shortest")
    settle(pg)
    assert page_scenario(pg).mission.duration_s == 40.5 and pg.input_value("#duration") == "40.5"
    assert shown_rate(pg) == solve_mobile(page_scenario(pg)).average_secrecy_rate_bps_hz

    # 4b. the robust design: eavesdropper uncertainty disks, the worst-case optimum and the nominal rate
    set_field(pg, "#radius", "[10, 30]")
    settle(pg)
    sc = page_scenario(pg)
    assert list(sc.nodes.eavesdropper_uncertainty_m) == [10.0, 30.0]
    assert pg.locator("#disk-layer ellipse.eavesdroppers").count() == 2
    robust = solve_mobile(sc)
    assert shown_rate(pg) == robust.average_secrecy_rate_bps_hz
    assert f"{robust.nominal_average_secrecy_rate_bps_hz:.4f} bps/Hz at the nominal" in pg.inner_text("#nominal-rate")
    static = solve_static(sc)  # the heat map and the quasi-stationary optimum follow the radius too
    assert pg.inner_text("#static-text").startswith(f"{static.secrecy_rate_bps_hz:.4f} bps/Hz")
    assert pg.get_attribute("#static-opt", "data-edit") == str(pg.evaluate("window.explorer.edit"))

    # 5. download the scenario as TOML; it loads with load_scenario and the CLI
    with pg.expect_download() as dl:
        pg.click("#dl-toml")
    path = tmp_path / "explorer.toml"
    shutil.copyfile(dl.value.path(), path)
    assert load_scenario(path).to_dict() == page_scenario(pg).to_dict()
    assert run_cli("show", str(path)).returncode == 0
    with pg.expect_download() as dl:
        pg.click("#dl-plan")
    plan = json.loads(Path(dl.value.path()).read_text())
    assert plan["average_secrecy_rate_bps_hz"] == solve_mobile(page_scenario(pg)).average_secrecy_rate_bps_hz

    # 6. latency: edit -> plan and numbers on screen, and edit -> heat map (recorded by the page)
    set_field(pg, "#radius", "0")  # back to the paper's model
    settle(pg)
    assert pg.locator("#disk-layer ellipse").count() == 0
    edits = []
    for k in range(6):
        set_field(pg, "#duration", str(45 + k))
        edits.append(settle(pg))
        drag_node(pg, '.node.eavesdroppers[data-index="1"]', 6 if k % 2 else -6, 4, steps=1)
        edits.append(settle(pg))
    entries = {e["edit"]: e for e in pg.evaluate("window.explorer.latency")}
    latency = {k: e["ms"] for k, e in entries.items()}
    heat = {e["edit"]: e["ms"] for e in pg.evaluate("window.explorer.heatLatency")}
    static = {e["edit"]: e["ms"] for e in pg.evaluate("window.explorer.staticLatency")}
    plan_ms = [latency[e] for e in edits if e in latency]
    heat_ms = [heat[e] for e in edits if e in heat]
    static_ms = [static[e] for e in edits if e in static]
    assert len(plan_ms) == len(edits) and len(heat_ms) >= 6 and len(static_ms) >= 6
    report = {"plan_ms": plan_ms, "heat_ms": heat_ms,
              "plan_median_ms": statistics.median(plan_ms), "plan_max_ms": max(plan_ms),
              "heat_median_ms": statistics.median(heat_ms), "heat_max_ms": max(heat_ms), "static_ms": static_ms,
              "static_median_ms": statistics.median(static_ms), "static_max_ms": max(static_ms),
              "plan_breakdown": [entries[e] for e in edits if e in entries]}
    (artifacts / "latency.json").write_text(json.dumps(report, indent=2) + "\n")
    print(f"\nexplorer latency (ms): {json.dumps({k: v for k, v in report.items() if k != 'plan_breakdown'})}"
          f"\nartifacts: {artifacts}")
    assert max(plan_ms) < WAIT_MS  # only a hang fails here; the numbers are reported, not judged
    wait_for_certificate(pg)
    last = pg.evaluate("window.explorer.edit")
    assert pg.get_attribute("#bound", "data-edit") == str(last)
    bound_ms = [e["ms"] for e in pg.evaluate("window.explorer.boundLatency") if e["edit"] == last]
    report["bound_after_last_edit_ms"] = bound_ms[0]
    (artifacts / "latency.json").write_text(json.dumps(report, indent=2) + "\n")
    print(f"certificate after the last edit: {bound_ms[0]:.0f} ms")
    pg.screenshot(path=str(artifacts / "explorer-after-edits.png"), full_page=True)


def jammer_path_end(pg) -> list[float]:
    """The rendered jammer path's last point, in map pixels."""
    last = pg.locator("#jammer-layer line.jammer-path").last
    return [float(last.get_attribute("x2")), float(last.get_attribute("y2"))]


def test_jammer_in_the_browser(page, artifacts, tmp_path):
    """Add the jammer with the button, drag its end, switch its scheme, remove it: the single-UAV view returns."""
    pg = page
    paper, preset = load_scenario("paper"), load_scenario("paper-jammer")
    pg.click("#reset")
    settle(pg)
    assert pg.inner_text("#jammer-toggle") == "add jammer" and pg.locator("#jammer-layer *").count() == 0

    # 1. "add jammer": the preset's jammer, 20 m from the transmitter's start and end; its schemes, its path
    pg.click("#jammer-toggle")
    settle(pg)
    sc = page_scenario(pg)
    assert sc.jammer.start_m == preset.jammer.start_m and sc.jammer.end_m == preset.jammer.end_m
    assert pg.inner_text("#jammer-toggle") == "remove jammer"
    assert pg.eval_on_selector_all("#scheme option", "os => os.map(o => o.value)") == ["proposed", "jammer-hover",
                                                                                      "jammer-straight"]
    ref = solve_mobile(sc)
    assert ref.average_secrecy_rate_bps_hz == solve_mobile(preset).average_secrecy_rate_bps_hz
    assert shown_rate(pg) == ref.average_secrecy_rate_bps_hz
    for scheme in ("jammer-hover", "jammer-straight"):
        want = solve_mobile(sc, scheme=scheme).average_secrecy_rate_bps_hz
        assert pg.inner_text(f'#rates td[data-scheme="{scheme}"]') == f"{want:.4f}"
    assert pg.locator('#rates td[data-scheme="2d"]').count() == 0
    alone = ref.no_jammer_average_secrecy_rate_bps_hz
    assert alone == solve_mobile(paper).average_secrecy_rate_bps_hz
    assert pg.inner_text("#no-jammer-rate") == f"without jammer: {alone:.4f} bps/Hz"
    assert pg.locator("#jammer-layer line.jammer-path").count() == ref.slots + 1
    assert pg.locator(".node.jammer-start").count() == 1 and pg.locator(".node.jammer-end").count() == 1
    assert pg.locator("#chart-p path.jammer-power").count() == 1 and pg.locator("#chart-z path.jammer-altitude").count() == 1
    assert pg.locator("#chart-r line.mark").count() == 1
    assert pg.get_attribute("#bound", "data-state") == "unavailable"
    assert pg.inner_text("#bound-text").startswith("no certificate for the jamming problem")
    assert pg.locator("#static-note").is_visible() and "transmitter alone" in pg.inner_text("#legend")
    pg.screenshot(path=str(artifacts / "explorer-jammer.png"), full_page=True)

    # 2. drag the jammer's end: the plan re-optimises, the path drawn ends at the new end
    before_path = pg.evaluate("window.explorer.solve.jammer.path_m")
    before_end = jammer_path_end(pg)
    drag_node(pg, ".node.jammer-end", 60, -25)
    settle(pg)
    sc = page_scenario(pg)
    assert sc.jammer.end_m[0] > preset.jammer.end_m[0] + 40 and sc.jammer.end_m[2] == preset.jammer.end_m[2]
    moved = solve_mobile(sc)
    assert shown_rate(pg) == moved.average_secrecy_rate_bps_hz
    path = pg.evaluate("window.explorer.solve.jammer.path_m")
    assert path[-1] == list(sc.jammer.end_m) and path != before_path
    assert path[1:-1] == moved.jammer_trajectory_m.tolist()
    assert jammer_path_end(pg) != before_end
    pg.select_option("#scheme", "jammer-straight")
    settle(pg)
    assert shown_rate(pg) == solve_mobile(sc, scheme="jammer-straight").average_secrecy_rate_bps_hz
    with pg.expect_download() as dl:  # the plan JSON carries the jammer
        pg.click("#dl-plan")
    plan = json.loads(Path(dl.value.path()).read_text())
    assert plan["scheme"] == "jammer-straight" and len(plan["jammer_trajectory_m"]) == moved.slots
    pg.check('input[name="tool"][value="remove"]')
    pg.click(".node.jammer-start")  # refused: the jammer goes with its button, not point by point
    assert pg.inner_text("#message").startswith("error: jammer.start_m: the jammer's start point cannot be removed alone")
    pg.check('input[name="tool"][value="move"]')
    pg.screenshot(path=str(artifacts / "explorer-jammer-dragged.png"), full_page=True)

    # 3. "remove jammer": the single-UAV view returns (its schemes, no jammer drawn, the certificate)
    pg.click("#jammer-toggle")
    settle(pg)
    assert page_scenario(pg).jammer is None and pg.inner_text("#jammer-toggle") == "add jammer"
    assert pg.evaluate("window.explorer.scheme") == "proposed"
    assert pg.eval_on_selector_all("#scheme option", "os => os.map(o => o.value)") == list(SCHEMES)
    assert shown_rate(pg) == solve_mobile(paper).average_secrecy_rate_bps_hz
    assert pg.locator("#jammer-layer *").count() == 0 and pg.locator(".node.jammer-end").count() == 0
    assert pg.locator("#no-jammer-rate").is_hidden() and pg.locator("#static-note").is_hidden()
    assert pg.locator("#chart-p path.jammer-power").count() == 0
    assert pg.locator('#rates td[data-scheme="2d"]').count() == 1
    assert pg.locator("#traj-layer line").count() == paper.mission.num_slots + 1
    wait_for_certificate(pg)
    pg.screenshot(path=str(artifacts / "explorer-jammer-removed.png"), full_page=True)

    # 4. "add jammer" again brings back the jammer as it was
    pg.click("#jammer-toggle")
    settle(pg)
    assert page_scenario(pg).jammer.end_m == sc.jammer.end_m
