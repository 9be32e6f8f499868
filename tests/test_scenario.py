"""Scenario schema: loading, presets, validation messages, round trips."""

from __future__ import annotations

import copy
import math
import tomllib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import run_cli

import uav_secrecy as us
from uav_secrecy import Scenario, ScenarioError, load_scenario
from uav_secrecy.scenario import dbm_to_watt, watt_to_dbm


def test_paper_preset_values(paper):
    assert paper.channel.path_loss_exponent == 2.0
    assert paper.nodes.receivers.shape == (3, 2) and paper.nodes.eavesdroppers.shape == (2, 2)
    assert paper.mission.num_slots == 100
    assert paper.mission.max_step_m == pytest.approx(12.5)
    assert paper.mission.peak_power_w == pytest.approx(4 * paper.mission.average_power_w, rel=1e-5)
    # link budget reading: SNR at 1 m for 30 dBm = 80 dB
    snr_db = 10 * math.log10(paper.channel.snr_per_watt_at_1m * paper.uav.max_power_w)
    assert snr_db == pytest.approx(80.0)


def test_immutable(paper):
    with pytest.raises(Exception):
        paper.uav = None  # type: ignore[misc]
    with pytest.raises(ValueError):
        paper.nodes.receivers[0, 0] = 5.0


def test_toml_round_trip(paper, tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(paper.to_toml(), encoding="utf-8")
    again = load_scenario(path)
    assert again.to_dict() == paper.to_dict()
    assert again == Scenario.from_dict(paper.to_dict(), name=again.name)


def test_overrides(paper):
    sc = paper.with_overrides({"mission.duration_s": 41.0, "nodes.eavesdropper_mode": "colluding"})
    assert sc.mission.num_slots == 82 and sc.eavesdropper_mode == "colluding"
    assert paper.mission.num_slots == 100  # original untouched
    with pytest.raises(ScenarioError, match="mission.duration_s"):
        paper.with_overrides({"mission.duration_s": 41.2})
    with pytest.raises(ScenarioError, match="did you mean 'duration_s'"):
        paper.with_overrides({"mission.duraton_s": 41.0})


def test_dbm_conversions():
    assert dbm_to_watt(30.0) == pytest.approx(1.0)
    assert watt_to_dbm(4.0) == pytest.approx(36.0206, abs=1e-4)
    np.testing.assert_allclose(dbm_to_watt(np.array([0.0, 30.0])), [1e-3, 1.0])


def _mutated(paper, section, key, value):
    d = copy.deepcopy(paper.to_dict())
    if value is _DELETE:
        del d[section][key]
    else:
        d[section][key] = value
    return d


_DELETE = object()

BAD_CASES = [
    ("channel", "path_loss_exponent", 5.0, "channel.path_loss_exponent"),
    ("channel", "path_loss_exponent", 1.0, "channel.path_loss_exponent"),
    ("channel", "path_loss_exponent", float("nan"), "channel.path_loss_exponent"),
    ("channel", "path_loss_exponent", "2", "channel.path_loss_exponent"),
    ("channel", "reference_gain_db", _DELETE, "channel.reference_gain_db"),
    ("channel", "noise_power_dbm", float("inf"), "channel.noise_power_dbm"),
    ("nodes", "receivers", [], "nodes.receivers"),
    ("nodes", "receivers", [[0.0, 1.0], [0.0, 1.0]], "nodes.receivers"),
    ("nodes", "receivers", [[0.0]], "nodes.receivers[0]"),
    ("nodes", "receivers", [[0.0, float("nan")]], "nodes.receivers[0]"),
    ("nodes", "eavesdroppers", "none", "nodes.eavesdroppers"),
    ("nodes", "eavesdropper_mode", "sometimes", "nodes.eavesdropper_mode"),
    ("uav", "altitude_min_m", 300.0, "uav.altitude_min_m"),
    ("uav", "altitude_min_m", -1.0, "uav.altitude_min_m"),
    ("uav", "max_power_dbm", True, "uav.max_power_dbm"),
    ("mission", "duration_s", 50.2, "mission.duration_s"),
    ("mission", "duration_s", -5.0, "mission.duration_s"),
    ("mission", "slot_s", 0.0, "mission.slot_s"),
    ("mission", "start_m", [0.0, 0.0, 400.0], "mission.start_m"),
    ("mission", "end_m", [0.0, 0.0], "mission.end_m"),
    ("mission", "max_speed_mps", -25.0, "mission.max_speed_mps"),
    ("mission", "max_climb_mps", -1.0, "mission.max_climb_mps"),
    ("mission", "average_power_dbm", 40.0, "mission.average_power_dbm"),
    ("mission", "peek_power_dbm", 36.0, "mission.peek_power_dbm"),
]


@pytest.mark.parametrize("section,key,value,named", BAD_CASES)
def test_bad_values_name_the_key(paper, section, key, value, named):
    with pytest.raises(ScenarioError) as err:
        Scenario.from_dict(_mutated(paper, section, key, value))
    msg = str(err.value)
    assert msg.startswith(named), msg
    assert "\n" not in msg
    assert ";" in msg  # a fix is suggested after the semicolon


def test_unknown_table_and_missing_table(paper):
    d = paper.to_dict()
    d["chanel"] = d.pop("channel")
    with pytest.raises(ScenarioError, match=r"chanel: unknown table; did you mean \[channel\]"):
        Scenario.from_dict(d)
    d = paper.to_dict()
    del d["uav"]
    with pytest.raises(ScenarioError, match="uav: missing table"):
        Scenario.from_dict(d)


def test_mission_is_optional(paper):
    d = paper.to_dict()
    del d["mission"]
    assert Scenario.from_dict(d).mission is None


def test_gr_and_eavesdropper_may_coincide(paper):
    d = paper.to_dict()
    d["nodes"]["eavesdroppers"] = [[0.0, 300.0]]
    assert Scenario.from_dict(d).nodes.num_eavesdroppers == 1


def test_file_errors(tmp_path):
    with pytest.raises(ScenarioError, match="unknown preset"):
        load_scenario("papr")
    with pytest.raises(ScenarioError, match="does not exist"):
        load_scenario(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[channel\n")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(bad)
    binary = tmp_path / "bin.toml"
    binary.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(ScenarioError, match="not UTF-8"):
        load_scenario(binary)
    with pytest.raises(ScenarioError, match="is a directory"):
        load_scenario(tmp_path)


_finite = st.floats(-2000, 2000, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(alpha=st.floats(2, 4), zmin=st.floats(10, 300), dz=st.floats(0, 200),
       k=st.integers(1, 5), j=st.integers(0, 4), data=st.data())
def test_random_valid_scenarios_round_trip(paper, alpha, zmin, dz, k, j, data):
    pts = st.lists(st.tuples(_finite, _finite).map(list), min_size=k, max_size=k,
                   unique_by=lambda p: (round(p[0], 3), round(p[1], 3)))
    eve = st.lists(st.tuples(_finite, _finite).map(list), min_size=j, max_size=j,
                   unique_by=lambda p: (round(p[0], 3), round(p[1], 3)))
    d = paper.to_dict()
    d["channel"]["path_loss_exponent"] = alpha
    d["nodes"]["receivers"] = data.draw(pts)
    d["nodes"]["eavesdroppers"] = data.draw(eve)
    d["uav"]["altitude_min_m"] = zmin
    d["uav"]["altitude_max_m"] = zmin + dz
    z0 = zmin + dz / 2
    d["mission"]["start_m"][2] = z0
    d["mission"]["end_m"][2] = z0
    sc = Scenario.from_dict(d)
    assert Scenario.from_dict(sc.to_dict()) == sc
    assert sc.nodes.num_receivers == k and sc.nodes.num_eavesdroppers == j


def test_unknown_top_level_key_is_called_a_key(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("bogus = 1\n" + us.load_scenario("paper").to_toml())
    with pytest.raises(ScenarioError, match="bogus: unknown top-level key"):
        us.load_scenario(path)
    r = run_cli("show", str(path))
    assert r.returncode == 2 and "unknown top-level key" in r.stderr and "table" not in r.stderr.split(";")[0]


# --------------------------------------------------------------------------- #
# Issue #29 item 12: `show paper > my.toml` gives TOML with the units and ranges as comments
# --------------------------------------------------------------------------- #
def test_show_prints_commented_toml_that_loads_back(tmp_path):
    from conftest import run_cli

    res = run_cli("show", "paper")
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    alpha = next(ln for ln in lines if ln.startswith("path_loss_exponent"))
    assert alpha.split("#", 1)[1].strip() == "number in [2, 4]", alpha
    assert any(ln.startswith("# eavesdropper_uncertainty_m") for ln in lines), "optional keys are listed"
    path = tmp_path / "my.toml"
    path.write_text(res.stdout, encoding="utf-8")
    assert load_scenario(path).to_dict() == load_scenario("paper").to_dict()


@settings(max_examples=60, deadline=None)
@given(alpha=st.floats(2.0, 4.0), gain=st.floats(-100.0, 0.0), zmin=st.floats(10.0, 300.0),
       dz=st.floats(0.0, 200.0), radius=st.one_of(st.just(0.0), st.floats(0.0, 500.0)),
       mission=st.booleans(), mode=st.sampled_from(["non-colluding", "colluding"]))
def test_commented_toml_round_trips(alpha, gain, zmin, dz, radius, mission, mode):
    sc = load_scenario("paper").with_overrides({
        "channel.path_loss_exponent": alpha, "channel.reference_gain_db": gain, "uav.altitude_min_m": zmin,
        "uav.altitude_max_m": zmin + dz, "nodes.eavesdropper_uncertainty_m": radius, "nodes.eavesdropper_mode": mode,
        "mission.start_m": [-305.0, 800.0, zmin], "mission.end_m": [-80.0, -200.0, zmin + dz]})
    if not mission:
        data = sc.to_dict()
        del data["mission"]
        sc = Scenario.from_dict(data, name="static-only")
    text = sc.to_toml(comments=True)
    assert Scenario.from_dict(tomllib.loads(text)).to_dict() == sc.to_dict()
    assert text.count("#") > len(sc.to_dict()["uav"]) + len(sc.to_dict()["channel"])
