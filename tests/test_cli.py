"""The CLI through the real console script: JSON contract, summaries, bad input (one line, exit 2)."""

from __future__ import annotations

import json
import os
import re
import stat

import pytest

from conftest import run_cli

import uav_secrecy as us


def test_static_json_contract():
    res = run_cli("static", "paper", "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    for key in ("secrecy_rate_bps_hz", "position_m", "power_w", "eavesdropper_mode",
                "benchmark_secrecy_rate_bps_hz", "benchmark_position_m"):
        assert key in out
    assert out["eavesdropper_mode"] == "non-colluding"
    assert out["secrecy_rate_bps_hz"] == pytest.approx(2.4844, abs=1e-3)
    assert out["position_m"] == pytest.approx([0.0, 434.9, 150.0], abs=1.0)
    assert out["benchmark_secrecy_rate_bps_hz"] == pytest.approx(1.9671, abs=1e-3)


def test_static_overrides_and_summary():
    res = run_cli("static", "paper", "--eavesdroppers", "colluding", "--power-dbm", "10", "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["eavesdropper_mode"] == "colluding"
    assert out["secrecy_rate_bps_hz"] == pytest.approx(1.5214, abs=1e-3)
    assert out["power_w"] == pytest.approx(0.01, rel=1e-6)
    res = run_cli("static", "paper")
    assert res.returncode == 0 and "optimal secrecy rate" in res.stdout and "2.484" in res.stdout


def test_show_round_trips(tmp_path):
    res = run_cli("show", "paper")
    assert res.returncode == 0 and "80 dB" in res.stdout
    path = tmp_path / "mine.toml"
    path.write_text(res.stdout, encoding="utf-8")
    again = run_cli("show", str(path))
    assert again.returncode == 0 and again.stdout.splitlines()[1:] == res.stdout.splitlines()[1:]


def test_mobile_json_contract(tmp_path):
    out_file = tmp_path / "plan.json"
    res = run_cli("mobile", "paper", "--scheme", "fhf-adaptive", "--duration", "41", "--json", "--out", str(out_file),
                  "--bound-time", "5")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    for key in ("scheme", "eavesdropper_mode", "duration_s", "slots", "average_secrecy_rate_bps_hz",
                "trajectory_m", "power_w", "secrecy_rate_bps_hz", "iterations", "converged", "wall_time_s",
                "solve_time_s", "bound_time_s", "compile_time_s"):
        assert key in out
    assert out["bound_time_s"] <= 5 * 1.1 and out["compile_time_s"] >= 0
    assert out["slots"] == 82 and len(out["trajectory_m"]) == 82 and len(out["power_w"]) == 82
    assert out["average_secrecy_rate_bps_hz"] >= 1.4434 * 0.998  # a reference implementation's value minus 0.2 %
    assert json.loads(out_file.read_text()) == out
    assert out["upper_bound_bps_hz"] >= out["average_secrecy_rate_bps_hz"]
    assert out["gap"] == pytest.approx(out["upper_bound_bps_hz"] / out["average_secrecy_rate_bps_hz"] - 1, rel=1e-9)


def test_bound_command_and_no_bound():
    res = run_cli("bound", "paper", "--duration", "41", "--eavesdroppers", "colluding", "--time-limit", "4", "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["upper_bound_bps_hz"] >= 0.6570 * 0.998  # the reference implementation's plan rate
    assert out["upper_bound_bps_hz"] >= out["plan_rate_bps_hz"]
    res = run_cli("mobile", "paper", "--scheme", "fhf-constant", "--duration", "41", "--no-bound", "--json")
    out = json.loads(res.stdout)
    assert out["upper_bound_bps_hz"] is None and out["gap"] is None and out["init"] == "fhf"


BAD = [
    (["static", "nosuchpreset"], "unknown preset"),
    (["static", "paper", "--eavesdroppers", "both"], "--eavesdroppers"),
    (["static", "paper", "--power-dbm", "abc"], "--power-dbm"),
    (["static", "paper", "--power-dbm", "nan"], "power"),
    (["static", "paper", "--frobnicate"], "--frobnicate"),
    (["mobile", "paper", "--duration", "40"], "40.5"),
    (["mobile", "paper", "--duration", "41.3"], "mission.duration_s"),
    (["mobile", "paper", "--scheme", "4d"], "--scheme"),
    (["mobile", "paper", "--method", "magic"], "--method"),
    (["nosuchcommand"], "nosuchcommand"),
]


@pytest.mark.parametrize("args,needle", BAD)
def test_bad_input_one_line_exit_2(args, needle):
    res = run_cli(*args)
    assert res.returncode == 2, (res.returncode, res.stdout, res.stderr)
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith("error: ") and needle in lines[0], lines[0]
    assert "Traceback" not in res.stderr and res.stdout == ""


def test_bad_scenario_files(tmp_path):
    cases = {
        "syntax.toml": ("[channel\n", "not valid TOML"),
        "alpha.toml": (None, "channel.path_loss_exponent"),
        "zorder.toml": (None, "uav.altitude_min_m"),
    }
    base = run_cli("show", "paper").stdout
    for name, (text, needle) in cases.items():
        if text is None:
            text = base.replace("path_loss_exponent = 2.0", "path_loss_exponent = 4.5") if name == "alpha.toml" else \
                base.replace("altitude_min_m = 150.0", "altitude_min_m = 260.0")
        path = tmp_path / name
        path.write_text(text, encoding="utf-8")
        res = run_cli("static", str(path))
        assert res.returncode == 2 and needle in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr


def test_out_file_not_half_written(tmp_path):
    target = tmp_path / "missing-dir" / "plan.json"
    res = run_cli("mobile", "paper", "--scheme", "fhf-constant", "--duration", "41", "--out", str(target))
    assert res.returncode == 2 and "--out" in res.stderr
    assert not target.exists()


def test_mobile_out_respects_the_umask(tmp_path):
    out = tmp_path / "plan.json"
    r = run_cli("mobile", "paper", "--scheme", "fhf-constant", "--no-bound", "--out", str(out))
    assert r.returncode == 0, r.stderr
    mask = os.umask(0o022)
    os.umask(mask)
    assert stat.S_IMODE(out.stat().st_mode) == 0o666 & ~mask
    assert json.loads(out.read_text())["scheme"] == "fhf-constant"


def test_work_limit_on_the_cli_is_deterministic_and_stated(tmp_path):
    runs = [run_cli("bound", "paper", "--duration", "42", "--work-limit", "5e7", "--json") for _ in range(2)]
    assert all(r.returncode == 0 for r in runs), runs[0].stderr
    a, b = (json.loads(r.stdout) for r in runs)
    assert a["upper_bound_bps_hz"] == b["upper_bound_bps_hz"] and "work limit" in a["budget"]
    r = run_cli("mobile", "paper", "--duration", "42", "--work-limit", "5e7", "--init", "fhf")
    assert r.returncode == 0, r.stderr
    assert "(budget: work limit 5e+07 cell operations)" in r.stdout and "time                   solve " in r.stdout
    res = us.solve_mobile("paper", duration_s=42.0, init="fhf", bound=True, bound_work_limit=5e7)
    assert res.bound_time_s > 0 and res.solve_time_s > 0 and res.wall_time_s >= res.bound_time_s
    assert res.upper_bound_bps_hz >= res.average_secrecy_rate_bps_hz and res.bound_budget.startswith("work limit")


# --------------------------------------------------------------------------- #
# the channel model on the command line
# --------------------------------------------------------------------------- #
def test_channel_and_environment_options_select_the_model_and_reach_the_json(tmp_path):
    res = run_cli("static", "paper", "--channel", "probabilistic-los", "--environment", "suburban", "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["channel_model"] == "probabilistic-los" and out["environment"] == "suburban"
    # --environment alone picks the model that has environments; the plain preset is free space
    res = run_cli("mobile", "paper", "--environment", "urban", "--duration", "45", "--no-bound", "--init", "fhf",
                  "--json", "--out", str(tmp_path / "plan.json"))
    assert res.returncode == 0, res.stderr
    plan = json.loads(res.stdout)
    assert plan["channel_model"] == "probabilistic-los" and plan["environment"] == "urban"
    assert json.loads((tmp_path / "plan.json").read_text()) == plan
    out = json.loads(run_cli("static", "paper", "--json").stdout)
    assert out["channel_model"] == "free-space" and "environment" not in out
    res = run_cli("bound", "paper", "--environment", "urban", "--duration", "45", "--work-limit", "3e7", "--json")
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["channel_model"] == "probabilistic-los"


def test_show_prints_the_channel_model_and_round_trips_it(tmp_path):
    scen = tmp_path / "plos.toml"
    text = run_cli("show", "paper").stdout.replace("noise_power_dbm = -80.0",
                                                   'noise_power_dbm = -80.0\nmodel = "probabilistic-los"\n'
                                                   'environment = "dense-urban"\nlos_a = 12.5')
    scen.write_text(text)
    res = run_cli("show", str(scen))
    assert res.returncode == 0, res.stderr
    assert "# channel model: probabilistic-los (environment = dense-urban" in res.stdout and "los_a = 12.5" in res.stdout
    again = tmp_path / "plos2.toml"
    again.write_text(res.stdout)
    assert run_cli("show", str(again)).stdout.split("\n", 1)[1] == res.stdout.split("\n", 1)[1]


@pytest.mark.parametrize("args, flag", [
    (("--environment", "city"), "--environment"),
    (("--channel", "plos"), "--channel"),
    (("--channel", "free-space", "--environment", "urban"), "--environment"),
])
def test_bad_channel_options_give_one_line_naming_the_option(args, flag):
    res = run_cli("static", "paper", *args)
    assert res.returncode == 2 and res.stdout == ""
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and flag in lines[0] and "Traceback" not in res.stderr


# --------------------------------------------------------------------------- #
# Issue #29 item 11: the CLI's wording
# --------------------------------------------------------------------------- #
def test_fly_hover_fly_schemes_do_not_read_as_failures():
    res = run_cli("mobile", "paper", "--scheme", "fhf-adaptive", "--no-bound")
    assert res.returncode == 0, res.stderr
    assert "method none" not in res.stdout and "not converged" not in res.stdout, res.stdout
    assert "fly-hover-fly path (Remark 1) with adaptive power: no trajectory to optimise" in res.stdout, res.stdout


def test_static_states_its_certified_gap_and_can_tighten_it():
    res = run_cli("static", "paper")
    assert res.returncode == 0, res.stderr
    assert re.search(r"optimality             certified within 0\.0\d\d bps/Hz \(0\.\d\d %\) of the best possible placement",
                     res.stdout), res.stdout
    assert "--gap" in res.stdout and "survived" not in res.stdout  # the search's details are in --json
    tight = json.loads(run_cli("static", "paper", "--gap", "0.004", "--json").stdout)
    assert tight["optimality_gap_bps_hz"] <= 0.004 and "survived" in tight["message"], tight["message"]
    assert tight["secrecy_rate_bps_hz"] >= 2.4844 - 1e-4
    res = run_cli("static", "paper", "--gap", "0")
    assert res.returncode == 2 and "--gap" in res.stderr


def test_bound_says_whether_the_tolerance_was_reached():
    short = run_cli("bound", "paper", "--duration", "50", "--tolerance", "0.001", "--work-limit", "2e8")
    assert short.returncode == 0, short.stderr
    assert "tolerance              0.1 %: not reached, the budget ran out first at a certified gap of" in short.stdout, \
        short.stdout
    easy = run_cli("bound", "paper", "--duration", "50", "--tolerance", "0.2", "--work-limit", "2e8")
    assert "tolerance              20 %: reached" in easy.stdout and "certified within" in easy.stdout, easy.stdout
    res = run_cli("bound", "paper", "--duration", "20")
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2 and len(lines) == 1 and "40.5 s" in lines[0] and "slots are" not in lines[0], lines


@pytest.mark.parametrize("args,flag", [
    (["mobile", "paper", "--scheme", "2d", "--altitude-m", "1000", "--no-bound"], "--altitude-m"),
    (["bound", "paper", "--scheme", "2d", "--altitude-m", "1000"], "--altitude-m"),
    (["static", "paper", "--power-dbm", "200"], "--power-dbm"),
])
def test_option_errors_name_the_option(args, flag):
    res = run_cli(*args)
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2 and len(lines) == 1 and lines[0].startswith(f"error: {flag}: "), lines


def test_mobile_status_in_the_users_language():
    res = run_cli("mobile", "paper", "--duration", "41", "--work-limit", "3e8")
    assert res.returncode == 0, res.stderr
    assert re.search(r"optimality             certified within \d\.\d\d % of the best possible \(upper bound \d\.\d{4} bps/Hz\)",
                     res.stdout), res.stdout
    assert re.search(r"optimisation           converged after \d+ AO iterations", res.stdout), res.stdout
    assert "tol=" not in res.stdout and "cell operations" in res.stdout


def test_evaluate_scores_under_the_scenarios_channel_and_says_when_the_plan_was_designed_under_another(tmp_path):
    plan = tmp_path / "plan.json"
    res = run_cli("mobile", "paper", "--environment", "urban", "--no-bound", "--init", "fhf", "--out", str(plan))
    assert res.returncode == 0, res.stderr
    same = run_cli("evaluate", "paper", str(plan), "--environment", "urban", "--samples", "20", "--json")
    assert same.returncode == 0 and "designed under" not in same.stderr, same.stderr
    out = json.loads(same.stdout)
    assert out["channel_model"] == "probabilistic-los" and out["environment"] == "urban" and "designed_channel" not in out
    assert out["nominal_average_secrecy_rate_bps_hz"] == pytest.approx(
        json.loads(plan.read_text())["average_secrecy_rate_bps_hz"], rel=1e-9)
    other = run_cli("evaluate", "paper", str(plan), "--samples", "20", "--json")
    assert other.returncode == 0
    out = json.loads(other.stdout)
    assert out["channel_model"] == "free-space" and out["designed_channel"] == "probabilistic-los (urban)"
    lines = [ln for ln in other.stderr.splitlines() if ln.startswith("warning:")]
    assert len(lines) == 1 and "designed under the probabilistic-los (urban) channel" in lines[0], other.stderr
