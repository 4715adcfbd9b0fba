"""Run configuration: frozen dataclasses, validated on construction, overridable by key.

Every field can be set as ``section.field=value`` (``--set`` on the command line).  Sections:
``road``, ``traffic``, ``scenario`` (the scenario spec), ``sensors``, ``planner``, ``sim``.  A TOML
file with the same sections is the file form of the same configuration.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import math
import re
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any

from nnmpc.params import NNMPCParams, TrackerParams
from nnmpc.profiles import enabled_extensions, switched_off
from nnmpc.vehicle import BicycleParams
from sumo_scenarios import ScenarioSpec, get_scenario
from sumo_scenarios.keys import NO_UNIT, param

PREDICTORS = ("cv", "sgan")
# The registered planners, by name -> the ``module:factory`` that builds one from a RunConfig
# (``cosim.planners.planner_factory``); a user's own ``module:factory`` is resolved the same way.
# Kept as text so that naming them (help texts, validation) imports no planner.
PLANNERS: dict[str, str] = {
    "nnmpc": "cosim.planners:nnmpc_planner",
    "game-tree": "cosim.planners:game_tree_planner",
    "probabilistic": "cosim.planners:probabilistic_planner",
    "game-tree-rule": "cosim.planners:game_tree_rule_planner",
    "probabilistic-rule": "cosim.planners:probabilistic_rule_planner",
    "keep-lane": "cosim.planners:keep_lane_planner",
    "sumo": "cosim.planners:sumo_planner",
    "ppo": "cosim.rl:ppo_planner",
}
ZONE_A_MODES = ("lane", "path")  # see cosim.cooperation
EGO_FILTERS = ("ekf", "none")  # see cosim.sensors


def _positive(owner: str, obj: Any, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
            raise ValueError(f"{owner}.{name} must be > 0, got {value!r}")


@dataclass(frozen=True)
class SensorConfig:
    """Zero-mean Gaussian sensor noise; both scales multiply every std.

    ``ego_filter``: ``ekf`` (the ego's pose fixes and wheel speed fused with the applied command
    by an extended Kalman filter, as the paper filters the ego's pose) or ``none`` (planner and
    trackers see each step's raw fix and wheel speed: our stress case, not the paper's setting).
    A scale of 0 switches that noise off (Table III's protocol varies one source at a time).
    """

    localization_scale: float = param(1.0, NO_UNIT, "multiplies every std of the ego's own fixes")
    perception_scale: float = param(
        1.0, NO_UNIT, "multiplies every std of the other vehicles' fixes"
    )
    localization_std_lon: float = param(0.3, "m", "std of the ego's position fix along its heading")
    localization_std_lat: float = param(
        0.1, "m", "std of the ego's position fix across its heading"
    )
    localization_std_heading: float = param(0.08, "rad", "std of the ego's heading fix")
    # not in the paper: a choice
    odometry_std_speed: float = param(0.05, "m/s", "std of the ego's wheel speed")
    perception_std_lon: float = param(
        0.1, "m", "std of other vehicles' position along their heading"
    )
    perception_std_lat: float = param(0.1, "m", "std of other vehicles' position across it")
    perception_std_heading: float = param(0.08, "rad", "std of other vehicles' heading")
    range: float = param(60.0, "m", "other vehicles farther than this are not perceived")
    history: int = param(60, NO_UNIT, "samples of each track's history given to the planner (3 s)")
    ego_filter: str = param("ekf", NO_UNIT, "the ego's state estimate: ekf or none (raw fixes)")
    # the EKF fuses its first heading fix with the lane's heading (inf: from the fix alone, as
    # the paper does)
    heading_prior_std: float = param(
        0.05, "rad", "1-sigma alignment of the ego with its lane at the start (inf: none)"
    )
    truth: bool = param(
        False, NO_UNIT, "switch: planner and agent see true states, no noise, no filters"
    )
    # The run begins mid-drive: without it every track starts at rest in its filter, and for
    # the first 0.3 s the planners see the traffic standing or drifting sideways
    settled_start: bool = param(
        True,
        NO_UNIT,
        "switch: at t = 0 the filters and histories have seen the last `history` samples of "
        "every vehicle in range, driving on at its speed",
    )

    def __post_init__(self) -> None:
        if self.ego_filter not in EGO_FILTERS:
            raise ValueError(
                f"sensors.ego_filter must be one of {', '.join(EGO_FILTERS)}, "
                f"got {self.ego_filter!r}"
            )
        for name in ("localization_scale", "perception_scale"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"sensors.{name} must be >= 0, got {value!r}")
        _positive(
            "sensors",
            self,
            "localization_std_lon",
            "localization_std_lat",
            "localization_std_heading",
            "odometry_std_speed",
            "perception_std_lon",
            "perception_std_lat",
            "perception_std_heading",
            "range",
            "history",
        )
        prior = self.heading_prior_std
        if not (isinstance(prior, int | float) and (0 < prior <= 10 or prior == math.inf)):
            raise ValueError(
                f"sensors.heading_prior_std must be in (0, 10] rad or inf, got {prior!r}"
            )
        # Beyond these the filters' covariances overflow and the runs mean nothing.
        limits = {"localization_scale": 20.0, "perception_scale": 20.0, "range": 1000.0,
                  "history": 1000}  # fmt: skip
        for name in [f.name for f in dataclasses.fields(self) if "_std_" in f.name]:
            limits[name] = 1.0 if name.endswith("heading") else 10.0  # [rad] / [m], [m/s]
        for name, hi in limits.items():
            if getattr(self, name) > hi:
                raise ValueError(f"sensors.{name} must be <= {hi:g}, got {getattr(self, name)!r}")


# "profile": the profile's (its preview_tracker extension: preview, else one-step)
TRACKERS = ("profile", "preview", "one-step")


@dataclass(frozen=True)
class PlannerConfig:
    name: str = param("nnmpc", NO_UNIT, "the planner (cosim.planners.PLANNERS) or module:factory")
    predictor: str = param("sgan", NO_UNIT, "the NNMPC's prediction model: sgan or cv")
    # a shipped checkpoint by name ("compact", "paper-size"; nnmpc.sgan.MODELS), or "default":
    # the profile's (its compact_network extension: compact, else paper-size)
    model: str = param(
        "default",
        NO_UNIT,
        "Social-GAN checkpoint: default (the profile's), a shipped name or a .pt",
    )
    device: str = param("cpu", NO_UNIT, "torch device of the Social-GAN")
    v_ref: float = param(5.0, "m/s", "reference speed of every planner")
    # "extended": every extension of ``nnmpc.profiles``; "paper": none, the paper's whole
    # configuration; "paper-algorithm": Algorithm 1's rules on our machinery
    profile: str = param(
        "extended", NO_UNIT, "the NNMPC's profile: extended, paper or paper-algorithm"
    )
    add: tuple[str, ...] = param((), NO_UNIT, "extensions switched on over the profile")
    drop: tuple[str, ...] = param((), NO_UNIT, "extensions switched off over the profile")
    soft_collision: bool = param(
        False, NO_UNIT, "NNMPC: safety as a penalty instead of a constraint"
    )
    # in every direction without the lateral_buffer extension, front and rear with it
    eps0: float = param(0.0, "m", "NNMPC: the default buffer eps_0 (0: the profile's)")
    max_vehicles: int = param(
        0, NO_UNIT, "NNMPC: N_veh, the nearest vehicles considered (0: the profile's, 12 or 3)"
    )
    tracker: str = param(
        "profile", NO_UNIT, "low-level control: profile (its own), preview (ours), one-step (paper)"
    )

    def __post_init__(self) -> None:
        if self.predictor not in PREDICTORS:
            raise ValueError(
                f"planner.predictor must be one of {', '.join(PREDICTORS)}, got {self.predictor!r}"
            )
        _positive("planner", self, "v_ref")
        if not (math.isfinite(self.eps0) and 0 <= self.eps0 <= 5):
            raise ValueError(f"planner.eps0 must be in [0, 5] m, got {self.eps0!r}")
        if isinstance(self.max_vehicles, bool) or not isinstance(self.max_vehicles, int):
            raise ValueError(f"planner.max_vehicles must be an integer, got {self.max_vehicles!r}")
        if not 0 <= self.max_vehicles <= 100:
            raise ValueError(f"planner.max_vehicles must be in [0, 100], got {self.max_vehicles!r}")
        if self.tracker not in TRACKERS:
            raise ValueError(
                f"planner.tracker must be one of {', '.join(TRACKERS)}, got {self.tracker!r}"
            )
        try:
            enabled_extensions(self.profile, self.add, self.drop)
        except ValueError as exc:
            raise ValueError(f"planner.profile / add / drop: {exc}") from None


SUMO_MIN_STEP = 0.001  # [s] the smallest --step-length SUMO accepts
MAX_STEPS = 1e6  # ticks per run: beyond, a run would take hours and its logs gigabytes


@dataclass(frozen=True)
class SimConfig:
    step_length: float = param(0.05, "s", "SUMO's step; the trackers run at this rate")
    time_limit: float = param(80.0, "s", "simulated time before a run is a timeout")
    lateral_resolution: float = param(0.8, "m", "SUMO's sublane width (sublane model on)")
    yield_range: float = param(20.0, "m", "how far ahead a driver looks for merging vehicles")
    zone_b_base: float = param(0.4, "m", "zone B's band beyond the lane boundary, before eta_p")
    zone_a: str = param("path", NO_UNIT, "zone A: the driver's own path, or lane (its corridor)")
    zone_a_clearance: float = param(0.3, "m", "with zone_a=path: the driver's width plus this")
    encounter_release: float = param(1.0, "s", "out of both zones this long ends an encounter")
    fcd_output: bool = param(True, NO_UNIT, "write fcd.xml (SUMO's trajectories, for replay)")
    ssm: bool = param(True, NO_UNIT, "SUMO's SSM device on the ego: min TTC, max DRAC, min PET")

    def __post_init__(self) -> None:
        _positive("sim", self, "step_length", "time_limit", "lateral_resolution", "yield_range")
        if not SUMO_MIN_STEP <= self.step_length <= 0.5:  # SUMO refuses steps below 1 ms
            raise ValueError(
                f"sim.step_length must be in [{SUMO_MIN_STEP}, 0.5] s, got {self.step_length!r}"
            )
        if self.time_limit / self.step_length > MAX_STEPS:
            raise ValueError(
                f"sim.time_limit / sim.step_length = {self.time_limit / self.step_length:.3g} "
                f"steps; at most {MAX_STEPS:g} per run"
            )
        if self.zone_a not in ZONE_A_MODES:
            raise ValueError(
                f"sim.zone_a must be one of {', '.join(ZONE_A_MODES)}, got {self.zone_a!r}"
            )
        for name in ("zone_b_base", "zone_a_clearance", "encounter_release"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"sim.{name} must be a finite number >= 0, got {value!r}")


# Sections of parameters set over what the planner section resolves: section -> (the class whose
# fields are its keys, {field: the key that sets it instead}).
PARAMETER_SECTIONS: dict[str, tuple[type, dict[str, str]]] = {
    "nnmpc": (
        NNMPCParams,
        {
            "v_ref": "planner.v_ref",
            "soft_collision": "planner.soft_collision",
            "max_agents": "planner.max_vehicles",
        },
    ),
    "tracker": (TrackerParams, {"one_step": "planner.tracker"}),
    "vehicle": (BicycleParams, {}),
}


# Keys added after batch stores were keyed by the configuration (``RunConfig.key_dict``), with
# the value that changes nothing a run computes (``sim.ssm`` only adds columns).
KEY_NEUTRAL = {
    "sensors.truth": False, "sim.ssm": True, "scenario.routes_file": "",
    "scenario.additional_files": "", "scenario.begin": 0.0, "scenario.warmup": 300.0,
}  # fmt: skip


@dataclass(frozen=True, eq=True)
class RunConfig:
    """One run's whole configuration.

    ``nnmpc``, ``tracker`` and ``vehicle`` hold only the values set explicitly (``{field:
    value}``), applied over what the planner section chooses (:func:`nnmpc_params`,
    :func:`tracker_params`, :func:`vehicle_params`); :meth:`to_dict` leaves them out while
    empty, so a run's ``summary.json`` and its batch key read as before they existed.
    """

    scenario: ScenarioSpec = field(default_factory=ScenarioSpec)
    sensors: SensorConfig = field(default_factory=SensorConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    nnmpc: dict[str, Any] = field(default_factory=dict)
    tracker: dict[str, Any] = field(default_factory=dict)
    vehicle: dict[str, Any] = field(default_factory=dict)

    __hash__ = None  # the parameter sections are dicts

    def __post_init__(self) -> None:
        for section, (schema, owned) in PARAMETER_SECTIONS.items():
            values = getattr(self, section)
            if not isinstance(values, dict):
                raise ValueError(f"{section} must be a table of fields, got {values!r}")
            names = {f.name for f in fields(schema)}
            for name in values:
                key = f"{section}.{name}"
                if name in owned or name not in names:
                    raise ValueError(unknown_key_message(key))
        # Valid now, not when the planner or the ego is built; a value the section would have
        # anyway is dropped, so that equal configurations read (and are keyed) alike.
        bare = None
        for section, resolve in _RESOLVERS.items():
            resolve(self)
            values = getattr(self, section)
            if values:
                bare = bare or dataclasses.replace(self, nnmpc={}, tracker={}, vehicle={})
                without = resolve(bare)
                kept = {k: v for k, v in values.items() if getattr(without, k) != v}
                object.__setattr__(self, section, kept)

    def to_dict(self) -> dict:
        data = dataclasses.asdict(self)
        for section in PARAMETER_SECTIONS:
            if not data[section]:
                del data[section]
        return data

    def key_dict(self) -> dict:
        """:meth:`to_dict` without the keys of ``KEY_NEUTRAL`` at their neutral values: what a
        batch keys a run by, so that a study stored before those keys existed resumes."""
        data = self.to_dict()
        for key, value in KEY_NEUTRAL.items():
            section, name = key.split(".")
            if data[section].get(name) == value:
                del data[section][name]
        return data

    @classmethod
    def from_dict(cls, data: dict) -> RunConfig:
        if not isinstance(data, dict):
            raise ValueError(f"expected a table for RunConfig, got {data!r}")
        data = dict(data)
        sections = {}
        for section, (schema, _) in PARAMETER_SECTIONS.items():
            values = data.pop(section, {})
            if not isinstance(values, dict):
                raise ValueError(f"{section} must be a table of fields, got {values!r}")
            defaults = schema()
            sections[section] = {
                name: _parse_like(getattr(defaults, name, None), value, f"{section}.{name}")
                for name, value in values.items()
            }
        return dataclasses.replace(_from_dict(cls, data), **sections)


def nnmpc_params(config: RunConfig) -> NNMPCParams:
    """The NNMPC's parameters: its profile and extension switches (``nnmpc.profiles``), the
    planner section's values, then every ``nnmpc.*`` key set."""
    pc = config.planner
    enabled = enabled_extensions(pc.profile, pc.add, pc.drop)
    values = switched_off(enabled)
    if pc.eps0 > 0:
        values["eps_lng"] = pc.eps0
        if "lateral_buffer" not in enabled:
            values["eps_lat"] = pc.eps0
    if pc.max_vehicles > 0:
        values["max_agents"] = pc.max_vehicles
    values.update(config.nnmpc)
    try:
        return NNMPCParams(
            v_ref=pc.v_ref, soft_collision=pc.soft_collision, **values
        )  # fmt: skip
    except ValueError as exc:
        raise _in_keys(exc, "NNMPCParams", "nnmpc") from None


def tracker_params(config: RunConfig) -> TrackerParams:
    """The low-level control's parameters: ``planner.tracker``'s set (``profile``: one-step
    unless the profile's ``preview_tracker`` extension is on), then ``tracker.*``."""
    pc = config.planner
    tracker = pc.tracker
    if tracker == "profile":
        on = "preview_tracker" in enabled_extensions(pc.profile, pc.add, pc.drop)
        tracker = "preview" if on else "one-step"
    base = TrackerParams.paper() if tracker == "one-step" else TrackerParams()
    try:
        return dataclasses.replace(base, **config.tracker)
    except ValueError as exc:
        raise _in_keys(exc, "TrackerParams", "tracker") from None


def predictor_model(config: RunConfig) -> str:
    """The Social-GAN checkpoint ``planner.model`` names (``default``: ``compact`` with the
    profile's ``compact_network`` extension, else ``paper-size``)."""
    pc = config.planner
    if pc.model != "default":
        return pc.model
    on = "compact_network" in enabled_extensions(pc.profile, pc.add, pc.drop)
    return "compact" if on else "paper-size"


def vehicle_params(config: RunConfig) -> BicycleParams:
    """The ego's bicycle model and actuators: the defaults, then ``vehicle.*``."""
    try:
        return BicycleParams(**config.vehicle)
    except ValueError as exc:
        raise _in_keys(exc, "BicycleParams", "vehicle") from None


def _in_keys(exc: ValueError, cls: str, section: str) -> ValueError:
    """``exc``'s message with ``cls.field`` named as the key ``section.field``."""
    return ValueError(str(exc).replace(f"{cls}.", f"{section}.").replace(f"{cls} ", f"{section} "))


_RESOLVERS = {"nnmpc": nnmpc_params, "tracker": tracker_params, "vehicle": vehicle_params}

# Section name in ``--set`` keys -> path of attributes from RunConfig.
SECTIONS: dict[str, tuple[str, ...]] = {
    "road": ("scenario", "road"),
    "traffic": ("scenario", "traffic"),
    "scenario": ("scenario",),
    "sensors": ("sensors",),
    "planner": ("planner",),
    "sim": ("sim",),
    **{section: (section,) for section in PARAMETER_SECTIONS},
}


def _from_dict(cls: type, data: dict) -> Any:
    if not isinstance(data, dict):
        raise ValueError(f"expected a table for {cls.__name__}, got {data!r}")
    defaults = cls()
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ValueError(f"unknown {cls.__name__} field(s): {', '.join(unknown)}")
    kwargs = {}
    for name, value in data.items():
        default = getattr(defaults, name)
        if is_dataclass(default):
            value = _from_dict(type(default), value)
        elif isinstance(default, tuple) and isinstance(value, list):  # from JSON
            value = tuple(value)
        kwargs[name] = value
    return cls(**kwargs)


# numbers as ASCII decimals ("inf" spelled out); NaN is no value of any key
_INT = re.compile(r"[+-]?[0-9]+", re.ASCII)
_FLOAT = re.compile(
    r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|[+-]?(?P<inf>inf|infinity)",
    re.ASCII | re.IGNORECASE,
)


def _parse_like(template: Any, value: Any, key: str) -> Any:
    """``value`` (text from ``--set``, or a TOML value) as the type of ``template``."""
    text = str(value).strip()
    try:
        if isinstance(template, bool):
            if isinstance(value, bool):
                return value
            low = text.lower()
            if low not in ("true", "false", "1", "0", "yes", "no"):
                raise ValueError
            return low in ("true", "1", "yes")
        if isinstance(template, int):
            if not _INT.fullmatch(text):  # int() also takes "1_0" and other scripts' digits
                raise ValueError
            return int(text)
        if isinstance(template, float):
            number = _FLOAT.fullmatch(text)
            if not number:
                raise ValueError
            if math.isinf(float(text)) and not number.group("inf"):
                raise ValueError(f"{key}={text!r}: out of range")
            return float(text)
        if isinstance(template, tuple):
            items = value if isinstance(value, list | tuple) else [v for v in text.split(",") if v]
            kind = type(template[0]) if template else str
            return tuple(kind(v) for v in items)
    except ValueError as exc:
        if "out of range" in str(exc):
            raise
        kind = type(template).__name__
        raise ValueError(
            f"{key}={text!r}: expected {'an' if kind == 'int' else 'a'} {kind}"
        ) from None
    return text


@dataclass(frozen=True)
class Key:
    """One configuration key: where it lives, its default, its unit and its meaning."""

    path: tuple[str, ...]  # attributes from RunConfig (a parameter section: (section, field))
    default: Any
    unit: str
    meaning: str


@functools.cache
def config_keys() -> dict[str, Key]:
    """Every key ``section.field`` of the configuration, in section order.  The ``nnmpc.*``
    defaults are the default profile's (``planner.profile=paper`` changes some)."""
    defaults = RunConfig()
    keys: dict[str, Key] = {}
    for section, path in SECTIONS.items():
        if section in PARAMETER_SECTIONS:
            continue
        obj = functools.reduce(getattr, path, defaults)
        for f in fields(obj):
            value = getattr(obj, f.name)
            if not is_dataclass(value):
                keys[f"{section}.{f.name}"] = Key(
                    (*path, f.name),
                    value,
                    f.metadata.get("unit", ""),
                    f.metadata.get("meaning", ""),
                )
    resolved = {
        "nnmpc": nnmpc_params(defaults),
        "tracker": tracker_params(defaults),
        "vehicle": vehicle_params(defaults),
    }
    for section, (schema, owned) in PARAMETER_SECTIONS.items():
        for f in fields(schema):
            if f.name not in owned:
                keys[f"{section}.{f.name}"] = Key(
                    (section, f.name), getattr(resolved[section], f.name),
                    f.metadata.get("unit", ""), f.metadata.get("meaning", ""),
                )  # fmt: skip
    return keys


def _canonical(key: str) -> str:
    """``scenario.road.length`` (the nested form of ``summary.json``) -> ``road.length``."""
    for section in ("road", "traffic"):
        if key.startswith(f"scenario.{section}."):
            return key.removeprefix("scenario.")
    return key


def unknown_key_message(key: str) -> str:
    """Why ``key`` is no configuration key, with the nearest one if there is one."""
    section, _, name = key.partition(".")
    owned = PARAMETER_SECTIONS.get(section, (None, {}))[1]
    if name in owned:
        return f"{key} is set by {owned[name]}, not by a key of its own"
    keys = config_keys()
    close = difflib.get_close_matches(key, keys, n=1, cutoff=0.75)
    if not close:  # the right field in the wrong section: planner.lambda_v -> nnmpc.lambda_v
        close = [k for k in keys if name and k.partition(".")[2] == name][:1]
    if not close:
        close = difflib.get_close_matches(key, keys, n=1, cutoff=0.6)
    if close:
        return f"unknown configuration key {key!r}; did you mean {close[0]!r}?"
    return f"unknown configuration key {key!r} (sections: {', '.join(SECTIONS)})"


def apply_values(config: RunConfig, values: Mapping[str, Any]) -> RunConfig:
    """A copy of ``config`` with every ``key -> value`` set, validated once at the end.

    Keys are ``section.field`` (``--set`` style); values are text or TOML values parsed as the
    field's type.  Unknown keys and invalid values raise ``ValueError`` naming them.  Setting all
    keys before validating makes the result independent of their order (eta_c_min and
    eta_c_max, say, may both move past each other's old value).
    """
    data = config.to_dict()
    keys = config_keys()
    for key, value in values.items():
        info = keys.get(_canonical(key))
        if info is None:
            raise ValueError(unknown_key_message(key))
        node = data
        for attr in info.path[:-1]:
            node = node.setdefault(attr, {})
        node[info.path[-1]] = _parse_like(info.default, value, key)
    return RunConfig.from_dict(data)


def parse_assignments(assignments: Sequence[str]) -> dict[str, str]:
    """``["key=value", ...]`` (``--set``) as ``{key: value}``; the last of a key wins."""
    values: dict[str, str] = {}
    for item in assignments:
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"--set expects key=value, got {item!r}")
        values[key.strip()] = value.strip()
    return values


def apply_overrides(config: RunConfig, assignments: Sequence[str]) -> RunConfig:
    """Apply ``key=value`` strings (``--set``)."""
    return apply_values(config, parse_assignments(assignments))


def toml_values(path: str | Path) -> dict[str, Any]:
    """The keys of a TOML file: tables ``[road]``, ``[nnmpc]``, ... or the nested form of
    ``summary.json``'s ``config`` (``[scenario.road]``, ...), as ``{section.field: value}``
    with lists as tuples."""
    try:
        data = tomllib.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ValueError(f"cannot read configuration file {str(path)!r}: {exc}") from None
    except RecursionError:  # tables nested thousands deep
        raise ValueError(f"configuration file {str(path)!r} is nested too deeply") from None
    values: dict[str, Any] = {}

    def walk(prefix: str, table: dict) -> None:
        if prefix.count(".") >= 2:  # section.field, or summary.json's scenario.road.field
            raise ValueError(f"{path}: {prefix!r} is nested deeper than any configuration key")
        for name, value in table.items():
            key = f"{prefix}.{name}" if prefix else name
            if isinstance(value, dict):
                walk(key, value)
            elif not prefix:
                raise ValueError(f"{path}: {name!r} must be a table such as [road]")
            elif isinstance(value, float) and not math.isfinite(value):  # 1e400 reads as inf
                raise ValueError(f"{path}: {key} = {value} is not a finite number")
            else:
                values[key] = tuple(value) if isinstance(value, list) else value

    walk("", data)
    return values


def resolve_config(
    scenario: str | ScenarioSpec,
    *,
    planner: str | None = None,
    seed: int | None = None,
    base: RunConfig | str | Path | Mapping[str, Any] | None = None,
    values: Mapping[str, Any] | None = None,
    assignments: Sequence[str] = (),
) -> RunConfig:
    """The configuration of a run, as the CLI, the API, batches and the environment resolve
    it, lowest precedence first:

    1. the preset ``scenario`` (at ``seed``, else 0) or a :class:`ScenarioSpec`;
    2. ``base``: a :class:`RunConfig` (its scenario replaced by 1), a TOML file
       (:func:`toml_values`) or the ``{key: value}`` a TOML file gives;
    3. ``planner`` and ``seed``;
    4. ``values`` (``{key: value}``), then ``assignments`` (``["key=value", ...]``).

    ``KeyError`` for an unknown preset, ``ValueError`` naming any other bad key or value.
    """
    spec = get_scenario(scenario, seed or 0) if isinstance(scenario, str) else scenario
    if isinstance(base, RunConfig):
        config = dataclasses.replace(base, scenario=spec)
    else:
        config = RunConfig(scenario=spec)
        if isinstance(base, str | Path):
            config = apply_values(config, toml_values(base))
        elif base:
            config = apply_values(config, base)
    flags: dict[str, Any] = {}
    if planner is not None:
        flags["planner.name"] = planner
    if seed is not None:
        flags["scenario.seed"] = seed
    return apply_values(config, {**flags, **(values or {}), **parse_assignments(assignments)})
