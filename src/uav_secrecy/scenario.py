"""Scenario files: a validated, immutable description of one secure-UAV setting.

A scenario is read from TOML (units in the key names) or from a built-in preset
(``"paper"``: the Section V values of Yao & Xu). Every key is checked; bad input
raises :class:`ScenarioError` whose message is one line naming the key and the fix.

Link budget
-----------
The received SNR at the reference distance of 1 m is
``P_dBm + reference_gain_db - noise_power_dbm`` (80 dB for the preset at 30 dBm:
the paper's "beta_0 = -30 dBm" is a gain, -30 dB). Internally the channel
power-to-noise ratio per watt at 1 m is ``snr_per_watt_at_1m = 1e3 * 10**((reference_gain_db - noise_power_dbm)/10)``
so that ``g(q, z) = snr_per_watt_at_1m / d**alpha`` (eqs. (1)-(2) divided by sigma^2).
"""

from __future__ import annotations

import copy
import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Literal, Mapping

import numpy as np

from .channels import MODEL_NAMES, MODELS, ChannelModel, model_class
from .propulsion import PropulsionModel
from .validation import ScenarioError, check_choice, did_you_mean
from .vocabulary import EAVESDROPPER_MODES, PRESETS

EavesdropperMode = Literal["non-colluding", "colluding"]

__all__ = [
    "EAVESDROPPER_MODES",
    "PRESETS",
    "ChannelConfig",
    "JammerConfig",
    "MissionConfig",
    "NodesConfig",
    "Scenario",
    "ScenarioError",
    "UAVConfig",
    "dbm_to_watt",
    "load_scenario",
    "watt_to_dbm",
]


def dbm_to_watt(dbm: float | np.ndarray) -> float | np.ndarray:
    """Power in dBm to watts: ``10**((dBm - 30)/10)``."""
    if np.ndim(dbm):
        return 10.0 ** ((np.asarray(dbm, dtype=float) - 30.0) / 10.0)
    return 10.0 ** ((float(dbm) - 30.0) / 10.0)


def watt_to_dbm(watt: float | np.ndarray) -> float | np.ndarray:
    """Power in watts to dBm."""
    return 10.0 * np.log10(watt) + 30.0


# --------------------------------------------------------------------------- #
# Config sections
# --------------------------------------------------------------------------- #
@dataclass(frozen=True)
class ChannelConfig:
    """The air-to-ground channel: the link budget and the gain law (:mod:`uav_secrecy.channels`).

    Parameters
    ----------
    path_loss_exponent : float
        alpha in [2, 4].
    reference_gain_db : float
        beta_0, channel power gain at 1 m, in dB (negative).
    noise_power_dbm : float
        sigma^2, receiver noise power in dBm.
    model : str
        The gain law (:data:`uav_secrecy.channels.MODEL_NAMES`): ``"free-space"`` (eqs. (1)-(2), the default)
        or ``"probabilistic-los"``.
    options : tuple of (key, value)
        The model's own ``[channel]`` keys as written in the scenario (e.g. ``environment``), validated.
    """

    path_loss_exponent: float
    reference_gain_db: float
    noise_power_dbm: float
    model: str = "free-space"
    options: tuple[tuple[str, Any], ...] = ()

    @property
    def snr_per_watt_at_1m(self) -> float:
        """beta_0 / sigma^2 with the power in watts: SNR at 1 m for 1 W transmit power."""
        return 1e3 * 10.0 ** ((self.reference_gain_db - self.noise_power_dbm) / 10.0)

    def gain_model(self) -> ChannelModel:
        """The gain law in metres (``rho = snr_per_watt_at_1m``), built once."""
        cached = self.__dict__.get("_gain_model")
        if cached is None:
            cached = model_class(self.model).from_config(self.path_loss_exponent, self.snr_per_watt_at_1m,
                                                          dict(self.options))
            self.__dict__["_gain_model"] = cached
        return cached


@dataclass(frozen=True, eq=False)
class NodesConfig:
    """Ground nodes: K >= 1 receivers (GRs) and J >= 0 eavesdroppers, horizontal positions in m.

    ``receivers`` has shape (K, 2), ``eavesdroppers`` shape (J, 2); both are read-only arrays.
    ``receiver_uncertainty_m`` (K,) and ``eavesdropper_uncertainty_m`` (J,) are the radii of the disks in
    which each node's true position lies (the listed position is the estimate; 0 = known exactly, the
    paper's model). With any radius > 0 the solvers design for the worst case over the disks.
    """

    receivers: np.ndarray
    eavesdroppers: np.ndarray
    eavesdropper_mode: EavesdropperMode
    receiver_uncertainty_m: np.ndarray | None = None
    eavesdropper_uncertainty_m: np.ndarray | None = None

    def __post_init__(self) -> None:
        for name, nodes in (("receiver_uncertainty_m", self.receivers),
                            ("eavesdropper_uncertainty_m", self.eavesdroppers)):
            value = getattr(self, name)
            radii = np.zeros(nodes.shape[0]) if value is None else np.array(value, dtype=float).reshape(-1)
            radii.setflags(write=False)
            object.__setattr__(self, name, radii)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, NodesConfig):
            return NotImplemented
        return (
            self.eavesdropper_mode == other.eavesdropper_mode
            and np.array_equal(self.receivers, other.receivers)
            and np.array_equal(self.eavesdroppers, other.eavesdroppers)
            and np.array_equal(self.receiver_uncertainty_m, other.receiver_uncertainty_m)
            and np.array_equal(self.eavesdropper_uncertainty_m, other.eavesdropper_uncertainty_m)
        )

    @property
    def robust(self) -> bool:
        """Whether any node position is uncertain (any radius > 0)."""
        return bool(np.any(self.receiver_uncertainty_m > 0) or np.any(self.eavesdropper_uncertainty_m > 0))

    __hash__ = None  # type: ignore[assignment]

    @property
    def num_receivers(self) -> int:
        return int(self.receivers.shape[0])

    @property
    def num_eavesdroppers(self) -> int:
        return int(self.eavesdroppers.shape[0])


@dataclass(frozen=True)
class UAVConfig:
    """UAV limits: altitude window [z_min, z_max] (m), the quasi-stationary power cap P (dBm) and the rotary-wing
    propulsion model (``[uav.propulsion]``, :class:`~uav_secrecy.propulsion.PropulsionModel`; None without one)."""

    altitude_min_m: float
    altitude_max_m: float
    max_power_dbm: float
    propulsion: PropulsionModel | None = None

    @property
    def max_power_w(self) -> float:
        return float(dbm_to_watt(self.max_power_dbm))


@dataclass(frozen=True)
class MissionConfig:
    """Mobile mission, Section II.B: fixed start/end (x, y, z) in m, duration T, slot t_s,
    speed limits (m/s), average and peak power (dBm); optionally a propulsion-energy budget (J) and the endpoint
    form (``final_waypoint_at_end``: the last of the N slots is the end point, N moves instead of eq. (5)'s N + 1)."""

    start_m: tuple[float, float, float]
    end_m: tuple[float, float, float]
    duration_s: float
    slot_s: float
    max_speed_mps: float
    max_climb_mps: float
    max_descent_mps: float
    average_power_dbm: float
    peak_power_dbm: float
    energy_budget_j: float | None = None
    final_waypoint_at_end: bool = False

    @property
    def num_slots(self) -> int:
        """N = T / t_s (validated to be an integer)."""
        return int(round(self.duration_s / self.slot_s))

    @property
    def num_moves(self) -> int:
        """Moves of the flight: N + 1 (eq. (5): start, N waypoints, end) or N in the endpoint form."""
        return self.num_slots + (0 if self.final_waypoint_at_end else 1)

    @property
    def max_step_m(self) -> float:
        """V = V~ t_s, largest horizontal move per slot (eq. 13)."""
        return self.max_speed_mps * self.slot_s

    @property
    def max_climb_step_m(self) -> float:
        return self.max_climb_mps * self.slot_s

    @property
    def max_descent_step_m(self) -> float:
        return self.max_descent_mps * self.slot_s

    @property
    def average_power_w(self) -> float:
        return float(dbm_to_watt(self.average_power_dbm))

    @property
    def peak_power_w(self) -> float:
        return float(dbm_to_watt(self.peak_power_dbm))


@dataclass(frozen=True)
class JammerConfig:
    """A cooperative jammer (``[jammer]``): a second UAV that radiates Gaussian noise to degrade the eavesdroppers.

    A flying jammer has ``start_m``/``end_m`` and its own motion limits and altitude window; a static one (ground
    or hovering) has ``fixed_m`` and only its power is optimised. Omitted limits take the transmitter's
    (``[mission]``, ``[uav]``); ``explicit`` names the keys the scenario gave, which is what it writes back.
    ``receivers_cancel_jamming`` (c = 1): the receivers know the jamming signal and remove it.
    """

    start_m: tuple[float, float, float] | None
    end_m: tuple[float, float, float] | None
    fixed_m: tuple[float, float, float] | None
    max_speed_mps: float
    max_climb_mps: float
    max_descent_mps: float
    altitude_min_m: float
    altitude_max_m: float
    average_power_dbm: float
    peak_power_dbm: float
    min_separation_m: float
    receivers_cancel_jamming: bool
    explicit: tuple[str, ...] = ()

    @property
    def is_static(self) -> bool:
        """A static jammer (``fixed_m``): only its power is optimised."""
        return self.fixed_m is not None

    @property
    def average_power_w(self) -> float:
        return float(dbm_to_watt(self.average_power_dbm))

    @property
    def peak_power_w(self) -> float:
        return float(dbm_to_watt(self.peak_power_dbm))

    def to_dict(self) -> dict[str, Any]:
        """The keys the scenario gave, in the TOML schema."""
        return {key: (list(v) if isinstance(v := getattr(self, key), tuple) else v) for key in _SCHEMA["jammer"]
                if key in self.explicit}


@dataclass(frozen=True)
class Scenario:
    """A validated, immutable scenario. Build it with :func:`load_scenario` or :meth:`from_dict`.

    Example
    -------
    >>> sc = load_scenario("paper")
    >>> sc.nodes.num_receivers, sc.mission.num_slots
    (3, 100)
    >>> sc.with_overrides({"nodes.eavesdropper_mode": "colluding"}).nodes.eavesdropper_mode
    'colluding'
    """

    channel: ChannelConfig
    nodes: NodesConfig
    uav: UAVConfig
    mission: MissionConfig | None = None
    jammer: JammerConfig | None = None
    name: str = "custom"
    source: str | None = field(default=None, compare=False)

    # -- convenience -------------------------------------------------------- #
    @property
    def eavesdropper_mode(self) -> str:
        return self.nodes.eavesdropper_mode

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python mapping in the TOML schema (round-trips through :meth:`from_dict`)."""
        d: dict[str, Any] = {
            "channel": {
                "path_loss_exponent": self.channel.path_loss_exponent,
                "reference_gain_db": self.channel.reference_gain_db,
                "noise_power_dbm": self.channel.noise_power_dbm,
                # the model only when it is not the paper's: the paper's scenarios keep their exact dicts
                **({"model": self.channel.model, **dict(self.channel.options)}
                   if self.channel.model != "free-space" else {}),
            },
            "nodes": {
                "receivers": self.nodes.receivers.tolist(),
                "eavesdroppers": self.nodes.eavesdroppers.tolist(),
                "eavesdropper_mode": self.nodes.eavesdropper_mode,
                # the radii only when some is positive: the paper's scenarios keep their exact dicts
                **{key: _radii_value(radii) for key, radii in (
                    ("eavesdropper_uncertainty_m", self.nodes.eavesdropper_uncertainty_m),
                    ("receiver_uncertainty_m", self.nodes.receiver_uncertainty_m)) if np.any(radii > 0)},
            },
            "uav": {
                "altitude_min_m": self.uav.altitude_min_m,
                "altitude_max_m": self.uav.altitude_max_m,
                "max_power_dbm": self.uav.max_power_dbm,
                **({"propulsion": self.uav.propulsion.to_table()} if self.uav.propulsion is not None else {}),
            },
        }
        if self.mission is not None:
            m = self.mission
            d["mission"] = {
                "start_m": list(m.start_m),
                "end_m": list(m.end_m),
                "duration_s": m.duration_s,
                "slot_s": m.slot_s,
                "max_speed_mps": m.max_speed_mps,
                "max_climb_mps": m.max_climb_mps,
                "max_descent_mps": m.max_descent_mps,
                "average_power_dbm": m.average_power_dbm,
                "peak_power_dbm": m.peak_power_dbm,
                # the extensions only when used: the paper's scenarios keep their exact dicts
                **({"energy_budget_j": m.energy_budget_j} if m.energy_budget_j is not None else {}),
                **({"final_waypoint_at_end": True} if m.final_waypoint_at_end else {}),
            }
        if self.jammer is not None:
            d["jammer"] = self.jammer.to_dict()
        return d

    def to_toml(self, comments: bool = False) -> str:
        """The scenario as TOML text in the public schema. ``comments=True`` (``uav-secrecy show``) adds each
        key's expected value, unit and range (the schema's description) and lists the optional keys and tables
        it leaves out, as comments: the text still loads back to the same scenario."""
        lines: list[str] = [f"# scenario {self.name}"]
        data = self.to_dict()
        if comments:
            lines.append("# every key is checked when loaded; units are in the key names, the expected values in the "
                         "comments")
        for section, keys in _SCHEMA.items():
            if section not in data:
                if comments:
                    lines += [f"\n# [{section}] (optional) with the keys"] + [f"# {k} = <{d}>" for k, d in keys.items()]
                continue
            lines.append(f"\n[{section}]")
            values = data[section]
            tables = {key: value for key, value in values.items() if isinstance(value, dict)}
            for key, value in values.items():
                if key in tables:
                    continue
                text = f"{key} = {_toml_value(value)}"
                lines.append(f"{text:<38}  # {keys[key]}" if comments else text)
            if comments:
                lines += [f"# {key} = <{desc}>   (optional)" for key, desc in keys.items()
                          if key not in values and f"{section}.{key}" in _OPTIONAL_KEYS]
            for key, table in tables.items():   # sub-tables ([uav.propulsion]) after the section's own keys
                lines.append(f"\n[{section}.{key}]")
                lines.extend(f"{k} = {_toml_value(v)}" for k, v in table.items())
        return "\n".join(lines) + "\n"

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, name: str = "custom", source: str | None = None) -> "Scenario":
        """Validate a mapping in the TOML schema; raises :class:`ScenarioError`."""
        return _build(data, name=name, source=source)

    def with_overrides(self, overrides: Mapping[str, Any]) -> "Scenario":
        """A new validated scenario with dotted keys replaced, e.g. ``{"mission.duration_s": 41}``."""
        data = copy.deepcopy(self.to_dict())
        for dotted, value in overrides.items():
            parts = dotted.split(".")
            if len(parts) != 2 or parts[0] not in _SCHEMA:
                raise ScenarioError(dotted, f"unknown scenario key; use one of {', '.join(_all_dotted_keys())}")
            section, key = parts
            if key not in _SCHEMA[section]:
                raise ScenarioError(dotted, _unknown_key_hint(key, _SCHEMA[section]))
            data.setdefault(section, {})[key] = value
        if "channel.model" in overrides:   # another model: the previous model's own keys no longer apply
            keep = model_class(str(overrides["channel.model"])).config_keys if overrides["channel.model"] in \
                MODEL_NAMES else {}
            for key in [k for m in MODELS for k in m.config_keys]:
                if key not in keep and f"channel.{key}" not in overrides:
                    data["channel"].pop(key, None)
        return _build(data, name=self.name, source=self.source)

    def without_jammer(self) -> "Scenario":
        """The same scenario without its ``[jammer]`` (the transmitter alone)."""
        return self if self.jammer is None else dataclasses.replace(self, jammer=None)

    def with_mode(self, mode: str | None) -> "Scenario":
        """Same scenario with another eavesdropper mode (``None`` keeps the current one)."""
        if mode is None or mode == self.nodes.eavesdropper_mode:
            return self
        return self.with_overrides({"nodes.eavesdropper_mode": mode})


# --------------------------------------------------------------------------- #
# Loading
# --------------------------------------------------------------------------- #
def load_scenario(path_or_preset: str | Path | Scenario) -> Scenario:
    """Load a scenario from a TOML file or a preset name (``"paper"``).

    Parameters
    ----------
    path_or_preset : str | Path | Scenario
        A preset name from :data:`PRESETS`, a path to a ``.toml`` file, or a scenario (returned as is).

    Output
    ------
    Scenario
        Validated and immutable.

    Raises
    ------
    ScenarioError
        Unknown preset, unreadable file or TOML, or any invalid key (one-line message).
    """
    if isinstance(path_or_preset, Scenario):
        return path_or_preset
    text_name = str(path_or_preset)
    if isinstance(path_or_preset, str) and text_name in PRESETS:
        text = resources.files("uav_secrecy.presets").joinpath(f"{text_name}.toml").read_text(encoding="utf-8")
        return _build(_parse_toml(text, text_name), name=text_name, source=f"preset:{text_name}")
    path = Path(path_or_preset)
    if not path.exists():
        if path.suffix == "" and "/" not in text_name:
            raise ScenarioError(None, f"unknown preset or missing file '{text_name}'; presets: {', '.join(PRESETS)}, or give a path to a .toml scenario file")
        raise ScenarioError(None, f"scenario file '{text_name}' does not exist; check the path or use a preset ({', '.join(PRESETS)})")
    if path.is_dir():
        raise ScenarioError(None, f"'{text_name}' is a directory; give a .toml scenario file")
    try:
        raw = path.read_bytes()
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ScenarioError(None, f"scenario file '{text_name}' is not UTF-8 text; save it as UTF-8 TOML") from None
    except OSError as exc:
        raise ScenarioError(None, f"cannot read scenario file '{text_name}' ({exc.strerror}); check permissions") from None
    return _build(_parse_toml(text, text_name), name=path.stem, source=str(path))


def _parse_toml(text: str, label: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except (tomllib.TOMLDecodeError, ValueError) as exc:  # tomllib raises plain ValueError for huge integers
        raise ScenarioError(None, f"'{label}' is not valid TOML ({' '.join(str(exc).split())[:200]}); fix the syntax") from None


# --------------------------------------------------------------------------- #
# Validation
# --------------------------------------------------------------------------- #
_SCHEMA: dict[str, dict[str, str]] = {
    "channel": {
        "path_loss_exponent": "number in [2, 4]",
        "reference_gain_db": "number (dB)",
        "noise_power_dbm": "number (dBm)",
        "model": " or ".join(repr(n) for n in MODEL_NAMES) + " (default 'free-space')",
        # each model's own keys (uav_secrecy.channels): only with that model
        **{key: f"{text} [model = {m.name!r}]" for m in MODELS for key, text in m.config_keys.items()},
    },
    "nodes": {
        "receivers": "list of [x, y] pairs in m",
        "eavesdroppers": "list of [x, y] pairs in m (may be empty)",
        "eavesdropper_mode": "'non-colluding' or 'colluding'",
        "eavesdropper_uncertainty_m": "radius in m (one for all) or a list with one per eavesdropper; default 0",
        "receiver_uncertainty_m": "radius in m (one for all) or a list with one per receiver; default 0",
    },
    "uav": {
        "altitude_min_m": "positive number (m)",
        "altitude_max_m": "positive number (m), at least altitude_min_m",
        "max_power_dbm": "number in [-100, 100] (dBm; 30 dBm = 1 W)",
        "propulsion": "table [uav.propulsion] of the rotary-wing power model (keys omitted take the defaults)",
    },
    "mission": {
        "start_m": "[x, y, z] in m, z inside the altitude window",
        "end_m": "[x, y, z] in m, z inside the altitude window",
        "duration_s": "positive number (s), a multiple of slot_s",
        "slot_s": "positive number (s)",
        "max_speed_mps": "positive number (m/s)",
        "max_climb_mps": "non-negative number (m/s)",
        "max_descent_mps": "non-negative number (m/s)",
        "average_power_dbm": "number in [-100, 100] (dBm), at most peak_power_dbm",
        "peak_power_dbm": "number in [-100, 100] (dBm)",
        "energy_budget_j": "positive number (J): the propulsion energy the flight may use",
        "final_waypoint_at_end": "true or false (default false): the last slot's waypoint is the end point",
    },
    "jammer": {
        "start_m": "[x, y, z] in m inside the jammer's altitude window (a flying jammer, with end_m)",
        "end_m": "[x, y, z] in m inside the jammer's altitude window",
        "fixed_m": "[x, y, z] in m, z >= 0: a static jammer (ground or hovering), instead of start_m/end_m",
        "max_speed_mps": "positive number (m/s); default mission.max_speed_mps",
        "max_climb_mps": "non-negative number (m/s); default mission.max_climb_mps",
        "max_descent_mps": "non-negative number (m/s); default mission.max_descent_mps",
        "altitude_min_m": "positive number (m); default uav.altitude_min_m",
        "altitude_max_m": "positive number (m), at least altitude_min_m; default uav.altitude_max_m",
        "average_power_dbm": "number in [-100, 100] (dBm), at most peak_power_dbm; default mission.average_power_dbm",
        "peak_power_dbm": "number in [-100, 100] (dBm); default mission.peak_power_dbm",
        "min_separation_m": "number >= 0 (m): the least distance between the two UAVs in every slot; default 10",
        "receivers_cancel_jamming": "true or false: the receivers know and remove the jamming; default false",
    },
}
_OPTIONAL_SECTIONS = {"mission", "jammer"}
_OPTIONAL_KEYS = {"nodes.eavesdropper_uncertainty_m", "nodes.receiver_uncertainty_m", "channel.model",
                  *(f"jammer.{key}" for key in _SCHEMA["jammer"]),
                  "uav.propulsion", "mission.energy_budget_j", "mission.final_waypoint_at_end",
                  *(f"channel.{key}" for m in MODELS for key in m.config_keys)}
_MAX_RADIUS_M = 1e6
_IGNORED_SECTIONS = {"meta"}  # free-form: name, description, notes
_MAX_NODES = 10_000
_COORD_LIMIT = 1e7  # m; beyond this the float model loses meaning
_POWER_DBM_RANGE = (-100.0, 100.0)
_GAIN_DB_RANGE = (-300.0, 300.0)


def _all_dotted_keys() -> list[str]:
    return [f"{s}.{k}" for s, keys in _SCHEMA.items() for k in keys]


def _unknown_key_hint(key: str, allowed: Mapping[str, str]) -> str:
    hint = did_you_mean(key, allowed) or f"allowed keys: {', '.join(allowed)}"
    return f"unknown key; {hint}"


def finite_number(value: Any, key: str, expect: str) -> float:
    """``value`` as a finite float, or a one-line :class:`ScenarioError` naming ``key`` (bools, strings,
    NaN/inf and integers too large for a float are rejected)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(key, f"expected {expect}, got {type(value).__name__} {value!r:.40}; write a plain number")
    try:
        v = float(value)
    except OverflowError:  # TOML integers have arbitrary size
        raise ScenarioError(key, f"integer with {len(str(abs(value)))} digits is too large; give a realistic number") from None
    if not math.isfinite(v):
        raise ScenarioError(key, f"must be finite, got {value}; give a real number")
    return v


def _in_range(v: float, key: str, lo: float, hi: float, fix: str) -> float:
    if not (lo <= v <= hi):
        raise ScenarioError(key, f"{v:g} is outside [{lo:g}, {hi:g}]; {fix}")
    return v


def _positive(v: float, key: str, fix: str = "use a positive value") -> float:
    if not v > 0:
        raise ScenarioError(key, f"must be > 0, got {v:g}; {fix}")
    return v


def _points(value: Any, key: str, dim: int, *, allow_empty: bool) -> np.ndarray:
    if not isinstance(value, list):
        raise ScenarioError(key, f"expected a list of [x, y] pairs, got {type(value).__name__}; write e.g. [[0.0, 300.0]]")
    if not value and not allow_empty:
        raise ScenarioError(key, "is empty; give at least one [x, y] position")
    if len(value) > _MAX_NODES:
        raise ScenarioError(key, f"has {len(value)} entries; at most {_MAX_NODES} are supported")
    out = np.empty((len(value), dim))
    for i, item in enumerate(value):
        if not isinstance(item, list) or len(item) != dim:
            raise ScenarioError(f"{key}[{i}]", f"expected [x, y] (two numbers in m), got {item!r:.40}; write e.g. [0.0, 300.0]")
        for c, coord in enumerate(item):
            out[i, c] = finite_number(coord, f"{key}[{i}]", "a coordinate in m")
            if abs(out[i, c]) > _COORD_LIMIT:
                raise ScenarioError(f"{key}[{i}]", f"coordinate {coord:g} m is beyond ±{_COORD_LIMIT:g} m; use metres relative to a local origin")
    # coincident nodes within one list are almost surely a typo (and make CoMP counting ambiguous)
    if len(out) > 1:
        diff = np.linalg.norm(out[:, None, :] - out[None, :, :], axis=-1) if len(out) <= 2000 else None
        if diff is not None:
            iu = np.triu_indices(len(out), 1)
            close = np.nonzero(diff[iu] < 1e-6)[0]
            if close.size:
                i, j = iu[0][close[0]], iu[1][close[0]]
                raise ScenarioError(key, f"entries {i} and {j} are at the same position {out[i].tolist()}; remove the duplicate or move one")
        else:
            uniq = np.unique(np.round(out, 6), axis=0)
            if len(uniq) < len(out):
                raise ScenarioError(key, "contains coincident positions; remove the duplicates")
    out.setflags(write=False)
    return out


def _vector3(value: Any, key: str) -> tuple[float, float, float]:
    if not isinstance(value, list) or len(value) != 3:
        raise ScenarioError(key, f"expected [x, y, z] (three numbers in m), got {value!r:.40}; write e.g. [0.0, 0.0, 200.0]")
    vals = tuple(finite_number(v, key, "a coordinate in m") for v in value)
    for v in vals:
        if abs(v) > _COORD_LIMIT:
            raise ScenarioError(key, f"coordinate {v:g} m is beyond ±{_COORD_LIMIT:g} m; use metres relative to a local origin")
    return vals  # type: ignore[return-value]


def _section(data: Mapping[str, Any], name: str) -> Mapping[str, Any]:
    sec = data[name]
    if not isinstance(sec, Mapping):
        raise ScenarioError(name, f"must be a table [{name}], got {type(sec).__name__}")
    for key in sec:
        if key not in _SCHEMA[name]:
            raise ScenarioError(f"{name}.{key}", _unknown_key_hint(key, _SCHEMA[name]))
    for key, expect in _SCHEMA[name].items():
        if key not in sec and f"{name}.{key}" not in _OPTIONAL_KEYS:
            raise ScenarioError(f"{name}.{key}", f"missing; add {key} = <{expect}> to [{name}]")
    return sec


def _radii(value: Any, key: str, count: int, what: str) -> np.ndarray:
    """Uncertainty radii (m): one number for every node, or a list with one per node; each finite, >= 0."""
    if value is None:
        return np.zeros(count)
    if isinstance(value, list):
        if len(value) != count:
            raise ScenarioError(key, f"has {len(value)} entries but there are {count} {what}; give one radius per "
                                     f"{what[:-1]} or a single number for all")
        radii = np.array([finite_number(v, f"{key}[{i}]", "a radius in m") for i, v in enumerate(value)])
    else:
        radii = np.full(count, finite_number(value, key, "a radius in m or a list of radii"))
    for i, r in enumerate(radii):
        if not 0.0 <= r <= _MAX_RADIUS_M:
            where = key if not isinstance(value, list) else f"{key}[{i}]"
            raise ScenarioError(where, f"{r:g} m is outside [0, {_MAX_RADIUS_M:g}]; give a radius >= 0 m (0 = position "
                                       "known exactly)")
    return radii


def _radii_value(radii: np.ndarray) -> float | list[float]:
    """One number when every radius is the same, else the list (the TOML form of :func:`_radii`)."""
    return float(radii[0]) if radii.size and np.all(radii == radii[0]) else radii.tolist()


def _build(data: Mapping[str, Any], *, name: str, source: str | None) -> Scenario:
    if not isinstance(data, Mapping):
        raise ScenarioError(None, "scenario must be a TOML document with [channel], [nodes], [uav] tables")
    for sec in data:
        if sec not in _SCHEMA and sec not in _IGNORED_SECTIONS:
            tables = ", ".join(f"[{s}]" for s in _SCHEMA)
            if not isinstance(data[sec], Mapping):  # `foo = 1` before any table: a key, not a table
                raise ScenarioError(str(sec), f"unknown top-level key; every key belongs in one of the tables {tables}")
            hint = did_you_mean(str(sec), _SCHEMA, quote="") or f"allowed tables: {tables}"
            hint = hint.replace("did you mean ", "did you mean [").replace("?", "]?") if hint.startswith("did") else hint
            raise ScenarioError(str(sec), f"unknown table; {hint}")
    for sec in _SCHEMA:
        if sec not in data and sec not in _OPTIONAL_SECTIONS:
            raise ScenarioError(sec, f"missing table; add a [{sec}] table with {', '.join(_SCHEMA[sec])}")

    # [channel]
    ch = _section(data, "channel")
    alpha = finite_number(ch["path_loss_exponent"], "channel.path_loss_exponent", "a number")
    _in_range(alpha, "channel.path_loss_exponent", 2.0, 4.0, "the LoS model needs alpha in [2, 4]")
    gain_db = finite_number(ch["reference_gain_db"], "channel.reference_gain_db", "a number in dB")
    _in_range(gain_db, "channel.reference_gain_db", *_GAIN_DB_RANGE, "give beta_0 in dB, e.g. -30")
    noise_dbm = finite_number(ch["noise_power_dbm"], "channel.noise_power_dbm", "a number in dBm")
    _in_range(noise_dbm, "channel.noise_power_dbm", -300.0, 100.0, "give sigma^2 in dBm, e.g. -80")
    channel = _build_channel(ch, alpha, gain_db, noise_dbm)

    # [nodes]
    nd = _section(data, "nodes")
    receivers = _points(nd["receivers"], "nodes.receivers", 2, allow_empty=False)
    eavesdroppers = _points(nd["eavesdroppers"], "nodes.eavesdroppers", 2, allow_empty=True)
    mode = check_choice("nodes.eavesdropper_mode", nd["eavesdropper_mode"], EAVESDROPPER_MODES)
    nodes = NodesConfig(receivers, eavesdroppers, mode,
                        _radii(nd.get("receiver_uncertainty_m"), "nodes.receiver_uncertainty_m", len(receivers),
                               "receivers"),
                        _radii(nd.get("eavesdropper_uncertainty_m"), "nodes.eavesdropper_uncertainty_m",
                               len(eavesdroppers), "eavesdroppers"))

    # [uav]
    uv = _section(data, "uav")
    zmin = _positive(finite_number(uv["altitude_min_m"], "uav.altitude_min_m", "a number in m"), "uav.altitude_min_m",
                     "the UAV flies above the ground (z > 0)")
    zmax = _positive(finite_number(uv["altitude_max_m"], "uav.altitude_max_m", "a number in m"), "uav.altitude_max_m",
                     "the UAV flies above the ground (z > 0)")
    if zmin > zmax:
        raise ScenarioError("uav.altitude_min_m", f"{zmin:g} m is above uav.altitude_max_m = {zmax:g} m; swap them or lower altitude_min_m")
    if zmax > _COORD_LIMIT:
        raise ScenarioError("uav.altitude_max_m", f"{zmax:g} m is beyond {_COORD_LIMIT:g} m; use a realistic altitude")
    pmax = finite_number(uv["max_power_dbm"], "uav.max_power_dbm", "a number in dBm")
    _in_range(pmax, "uav.max_power_dbm", *_POWER_DBM_RANGE, "give the power in dBm (30 dBm = 1 W)")
    propulsion = PropulsionModel.from_table(uv["propulsion"]) if "propulsion" in uv else None
    uav = UAVConfig(zmin, zmax, pmax, propulsion)

    mission = _build_mission(data, uav) if "mission" in data else None
    if mission is not None and mission.energy_budget_j is not None and propulsion is None:
        uav = UAVConfig(zmin, zmax, pmax, PropulsionModel())   # a budget implies the default model
    jammer = _build_jammer(data, uav, mission) if "jammer" in data else None
    return Scenario(channel=channel, nodes=nodes, uav=uav, mission=mission, jammer=jammer, name=name, source=source)


def _build_channel(ch: Mapping[str, Any], alpha: float, gain_db: float, noise_dbm: float) -> ChannelConfig:
    """The ``[channel]`` table: the link budget, the model and the model's own keys (validated by the model)."""
    name = check_choice("channel.model", ch.get("model", "free-space"), MODEL_NAMES)
    cls = model_class(name)
    generic = {"path_loss_exponent", "reference_gain_db", "noise_power_dbm", "model"}
    for key in ch:
        if key not in generic and key not in cls.config_keys:
            owner = next(m.name for m in MODELS if key in m.config_keys)
            raise ScenarioError(f"channel.{key}", f"is a key of model = {owner!r}, not of {name!r}; set "
                                                  f"model = {owner!r} or remove the key")
    options = tuple((key, ch[key]) for key in cls.config_keys if key in ch)
    config = ChannelConfig(alpha, gain_db, noise_dbm, name, options)
    model = config.gain_model()                      # validates the model's keys (one-line errors)
    # canonical options: what rebuilds the same model (e.g. the default environment written out)
    canonical = tuple(model.config().items())
    return ChannelConfig(alpha, gain_db, noise_dbm, name, canonical) if canonical != options else config


def _build_mission(data: Mapping[str, Any], uav: UAVConfig) -> MissionConfig:
    ms = _section(data, "mission")
    start = _vector3(ms["start_m"], "mission.start_m")
    end = _vector3(ms["end_m"], "mission.end_m")
    for key, point in (("mission.start_m", start), ("mission.end_m", end)):
        if not (uav.altitude_min_m - 1e-9 <= point[2] <= uav.altitude_max_m + 1e-9):
            raise ScenarioError(key, f"altitude {point[2]:g} m is outside [uav.altitude_min_m, uav.altitude_max_m] = "
                                     f"[{uav.altitude_min_m:g}, {uav.altitude_max_m:g}] m; move it into the altitude window")
    duration = _positive(finite_number(ms["duration_s"], "mission.duration_s", "a number in s"), "mission.duration_s")
    slot = _positive(finite_number(ms["slot_s"], "mission.slot_s", "a number in s"), "mission.slot_s")
    ratio = duration / slot
    if not math.isfinite(ratio) or ratio > 200_000:
        raise ScenarioError("mission.slot_s", f"{duration:g} s / {slot:g} s slots is too many slots (max 200000); "
                                              "use longer slots or a shorter mission")
    if abs(ratio - round(ratio)) > 1e-6 * max(1.0, ratio):
        lo = math.floor(ratio) * slot
        raise ScenarioError("mission.duration_s", f"{duration:g} s is not a multiple of mission.slot_s = {slot:g} s; "
                                                  f"use e.g. {max(lo, slot):g} or {lo + slot:g}")
    if round(ratio) < 1:
        raise ScenarioError("mission.duration_s", f"{duration:g} s is shorter than one slot ({slot:g} s); lengthen it")
    if round(ratio) > 200_000:
        raise ScenarioError("mission.slot_s", f"{int(round(ratio))} slots is too many (max 200000); use longer slots")
    speed = _positive(finite_number(ms["max_speed_mps"], "mission.max_speed_mps", "a number in m/s"), "mission.max_speed_mps")
    climb = finite_number(ms["max_climb_mps"], "mission.max_climb_mps", "a number in m/s")
    descent = finite_number(ms["max_descent_mps"], "mission.max_descent_mps", "a number in m/s")
    for key, v in (("mission.max_climb_mps", climb), ("mission.max_descent_mps", descent)):
        if v < 0:
            raise ScenarioError(key, f"must be >= 0, got {v:g}; give a speed magnitude in m/s")
    p_ave = finite_number(ms["average_power_dbm"], "mission.average_power_dbm", "a number in dBm")
    p_peak = finite_number(ms["peak_power_dbm"], "mission.peak_power_dbm", "a number in dBm")
    _in_range(p_ave, "mission.average_power_dbm", *_POWER_DBM_RANGE, "give the power in dBm (30 dBm = 1 W)")
    _in_range(p_peak, "mission.peak_power_dbm", *_POWER_DBM_RANGE, "give the power in dBm (30 dBm = 1 W)")
    if p_ave > p_peak + 1e-12:
        raise ScenarioError("mission.average_power_dbm", f"{p_ave:g} dBm is above mission.peak_power_dbm = {p_peak:g} dBm; "
                                                         "the average power cannot exceed the peak power")
    budget = None
    if "energy_budget_j" in ms:
        budget = _positive(finite_number(ms["energy_budget_j"], "mission.energy_budget_j", "a number in J"),
                           "mission.energy_budget_j", "give the propulsion energy the flight may use, in J")
    at_end = ms.get("final_waypoint_at_end", False)
    if not isinstance(at_end, bool):
        raise ScenarioError("mission.final_waypoint_at_end", f"expected true or false, got {at_end!r:.40}; write "
                                                             "final_waypoint_at_end = true or false")
    return MissionConfig(start, end, duration, slot, speed, climb, descent, p_ave, p_peak, budget, at_end)


#: the keys of a flying jammer only (a static one, ``fixed_m``, does not move)
_JAMMER_MOTION_KEYS = ("start_m", "end_m", "max_speed_mps", "max_climb_mps", "max_descent_mps", "altitude_min_m",
                       "altitude_max_m")
DEFAULT_MIN_SEPARATION_M = 10.0


def _build_jammer(data: Mapping[str, Any], uav: UAVConfig, mission: MissionConfig | None) -> JammerConfig:
    """The ``[jammer]`` table: a flying jammer (``start_m``, ``end_m``) or a static one (``fixed_m``)."""
    js = _section(data, "jammer")
    if mission is None:
        raise ScenarioError("jammer", "a jammer flies with the mobile mission; add a [mission] table or remove [jammer]")
    if "fixed_m" in js:
        extra = next((k for k in _JAMMER_MOTION_KEYS if k in js), None)
        if extra is not None:
            raise ScenarioError(f"jammer.{extra}", "a static jammer (jammer.fixed_m) does not move; remove "
                                                   f"jammer.{extra}, or remove fixed_m for a flying jammer")
        fixed = _vector3(js["fixed_m"], "jammer.fixed_m")
        if fixed[2] < 0:
            raise ScenarioError("jammer.fixed_m", f"altitude {fixed[2]:g} m is below the ground; give z >= 0 (0 = on the "
                                                  "ground)")
        if fixed[2] < 1e-6:
            nodes = data.get("nodes", {})
            for key in ("receivers", "eavesdroppers"):
                for i, w in enumerate(nodes.get(key, []) if isinstance(nodes, Mapping) else []):
                    if isinstance(w, list) and len(w) == 2 and all(isinstance(v, (int, float)) for v in w) and \
                            math.hypot(fixed[0] - w[0], fixed[1] - w[1]) < 1e-3:
                        raise ScenarioError("jammer.fixed_m", f"is on the ground at nodes.{key}[{i}] (an infinite "
                                                              "gain); move it or raise it above the ground")
    else:
        fixed = None
        for key in ("start_m", "end_m"):
            if key not in js:
                raise ScenarioError(f"jammer.{key}", f"missing; a flying jammer needs start_m and end_m ([x, y, z] in m), "
                                                     "a static one fixed_m instead")

    def number(key: str, default: float, expect: str) -> float:
        return finite_number(js[key], f"jammer.{key}", expect) if key in js else default

    zmin = number("altitude_min_m", uav.altitude_min_m, "a number in m")
    zmax = number("altitude_max_m", uav.altitude_max_m, "a number in m")
    for key, v in (("altitude_min_m", zmin), ("altitude_max_m", zmax)):
        _positive(v, f"jammer.{key}", "the jammer flies above the ground (z > 0)")
    if zmin > zmax:
        raise ScenarioError("jammer.altitude_min_m", f"{zmin:g} m is above the jammer's altitude_max_m = {zmax:g} m; "
                                                     "swap them or lower altitude_min_m")
    start = end = None
    if fixed is None:
        start = _vector3(js["start_m"], "jammer.start_m")
        end = _vector3(js["end_m"], "jammer.end_m")
        for key, point in (("jammer.start_m", start), ("jammer.end_m", end)):
            if not (zmin - 1e-9 <= point[2] <= zmax + 1e-9):
                raise ScenarioError(key, f"altitude {point[2]:g} m is outside the jammer's altitude window [{zmin:g}, "
                                         f"{zmax:g}] m (jammer.altitude_min_m, jammer.altitude_max_m); move it into "
                                         "the window")
    speed = _positive(number("max_speed_mps", mission.max_speed_mps, "a number in m/s"), "jammer.max_speed_mps")
    climb = number("max_climb_mps", mission.max_climb_mps, "a number in m/s")
    descent = number("max_descent_mps", mission.max_descent_mps, "a number in m/s")
    for key, v in (("max_climb_mps", climb), ("max_descent_mps", descent)):
        if v < 0:
            raise ScenarioError(f"jammer.{key}", f"must be >= 0, got {v:g}; give a speed magnitude in m/s")
    p_ave = number("average_power_dbm", mission.average_power_dbm, "a number in dBm")
    p_peak = number("peak_power_dbm", mission.peak_power_dbm, "a number in dBm")
    for key, v in (("average_power_dbm", p_ave), ("peak_power_dbm", p_peak)):
        _in_range(v, f"jammer.{key}", *_POWER_DBM_RANGE, "give the power in dBm (30 dBm = 1 W)")
    if p_ave > p_peak + 1e-12:
        raise ScenarioError("jammer.average_power_dbm", f"{p_ave:g} dBm is above the jammer's peak_power_dbm = "
                                                        f"{p_peak:g} dBm; the average power cannot exceed the peak")
    separation = number("min_separation_m", DEFAULT_MIN_SEPARATION_M, "a distance in m")
    if separation < 0:
        raise ScenarioError("jammer.min_separation_m", f"must be >= 0, got {separation:g}; give a distance in m "
                                                       "(0: no separation constraint)")
    cancel = js.get("receivers_cancel_jamming", False)
    if not isinstance(cancel, bool):
        raise ScenarioError("jammer.receivers_cancel_jamming", f"expected true or false, got {cancel!r:.40}")
    for which, tx, jam in (("start", mission.start_m, start or fixed), ("end", mission.end_m, end or fixed)):
        gap = math.dist(tx, jam)
        if gap < separation:
            key = "jammer.fixed_m" if fixed is not None else f"jammer.{which}_m"
            raise ScenarioError(key, f"is {gap:.3g} m from the transmitter's {which} (mission.{which}_m), closer than "
                                     f"jammer.min_separation_m = {separation:g} m; move it or lower min_separation_m")
    return JammerConfig(start, end, fixed, speed, climb, descent, zmin, zmax, p_ave, p_peak, separation, cancel,
                        tuple(k for k in _SCHEMA["jammer"] if k in js))


def _toml_value(value: Any) -> str:
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)
