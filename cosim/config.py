"""Run configuration: frozen dataclasses, validated on construction, overridable by key.

Every field can be set as ``section.field=value`` (``--set`` on the command line).  Sections:
``road``, ``traffic``, ``scenario`` (the scenario spec), ``sensors``, ``planner``, ``sim``.  A TOML
file with the same sections is the file form of the same configuration.
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
from dataclasses import dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any

from nnmpc.profiles import enabled_extensions
from sumo_scenarios import ScenarioSpec

PREDICTORS = ("cv", "sgan")
# the registered planners (cosim.planners.PLANNERS; named here for help texts that must not
# import the planners)
PLANNER_NAMES = ("nnmpc", "game-tree", "probabilistic", "keep-lane", "sumo")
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

    localization_scale: float = 1.0
    perception_scale: float = 1.0
    localization_std_lon: float = 0.3  # [m] ego position, along its heading
    localization_std_lat: float = 0.1  # [m] across its heading
    localization_std_heading: float = 0.08  # [rad]
    odometry_std_speed: float = 0.05  # [m/s] ego wheel speed (not in the paper: a choice)
    perception_std_lon: float = 0.1  # [m] other vehicles' position
    perception_std_lat: float = 0.1  # [m]
    perception_std_heading: float = 0.08  # [rad]
    range: float = 60.0  # [m] other vehicles farther than this are not perceived
    history: int = 60  # samples of each track's history handed to the planner (3 s at 20 Hz)
    ego_filter: str = "ekf"  # "ekf" or "none" (see above)
    # [rad] the ego starts aligned with its lane to within this (1 sigma): the EKF fuses its
    # first heading fix with the lane's heading (inf: from the fix alone, as the paper does)
    heading_prior_std: float = 0.05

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


TRACKERS = ("preview", "one-step")


@dataclass(frozen=True)
class PlannerConfig:
    name: str = "nnmpc"  # see ``cosim.planners.PLANNERS``
    predictor: str = "sgan"  # prediction model of the NNMPC: sgan (shipped weights) or cv
    # Social-GAN checkpoint: a shipped one by name ("default" = "compact", "paper-size";
    # nnmpc.sgan.MODELS) or a path to a .pt
    model: str = "default"
    device: str = "cpu"  # torch device of the Social-GAN
    v_ref: float = 5.0  # [m/s] reference speed
    # NNMPC: "extended" (every extension of ``nnmpc.profiles``) or "paper" (none: the method as
    # the paper writes it); ``add`` / ``drop`` switch single extensions on / off over it.
    profile: str = "extended"
    add: tuple[str, ...] = ()
    drop: tuple[str, ...] = ()
    soft_collision: bool = False  # NNMPC: safety as a penalty instead of a constraint
    # [m] NNMPC: the default buffer eps_0, in every direction without the lateral_buffer
    # extension, front and rear with it (0: the profile's, nnmpc.profiles)
    eps0: float = 0.0
    max_vehicles: int = 0  # NNMPC: N_veh, the nearest vehicles considered (0: 12)
    rollout_rate_limits: bool = True  # NNMPC: False: rollouts without the actuators' slew rates
    # the low-level control: "preview" (ours) or "one-step" (the paper's PID and one-step MPC)
    tracker: str = "preview"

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
    step_length: float = 0.05  # [s] SUMO step; trackers run at this rate
    time_limit: float = 80.0  # [s] of simulated time
    lateral_resolution: float = 0.8  # [m] SUMO sublane width (sublane model on)
    yield_range: float = 20.0  # [m] how far ahead a driver looks for merging vehicles
    zone_b_base: float = 0.4  # [m] zone B band beyond the lane boundary, before eta_p
    zone_a: str = "path"  # zone A is the driver's own path, or "lane" its whole lane corridor
    zone_a_clearance: float = 0.3  # [m] with zone_a="path": the driver's width plus this
    encounter_release: float = 1.0  # [s] out of both zones this long ends an encounter
    fcd_output: bool = True  # write fcd.xml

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


@dataclass(frozen=True)
class RunConfig:
    scenario: ScenarioSpec = field(default_factory=ScenarioSpec)
    sensors: SensorConfig = field(default_factory=SensorConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    sim: SimConfig = field(default_factory=SimConfig)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> RunConfig:
        return _from_dict(cls, data)


# Section name in ``--set`` keys -> path of attributes from RunConfig.
SECTIONS: dict[str, tuple[str, ...]] = {
    "road": ("scenario", "road"),
    "traffic": ("scenario", "traffic"),
    "scenario": ("scenario",),
    "sensors": ("sensors",),
    "planner": ("planner",),
    "sim": ("sim",),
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
        kwargs[name] = _from_dict(type(default), value) if is_dataclass(default) else value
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


def _resolve(key: str) -> tuple[str, ...]:
    """Attribute path of ``section.field`` (or a full path such as ``scenario.road.length``)."""
    section, _, rest = key.partition(".")
    if section not in SECTIONS or not rest:
        raise ValueError(f"unknown configuration key {key!r} (sections: {', '.join(SECTIONS)})")
    return SECTIONS[section] + tuple(rest.split("."))


def apply_values(config: RunConfig, values: dict[str, Any]) -> RunConfig:
    """A copy of ``config`` with every ``key -> value`` set, validated once at the end.

    Keys are ``section.field`` (``--set`` style); values are text or TOML values parsed as the
    field's type.  Unknown keys and invalid values raise ``ValueError`` naming them.  Setting all
    keys before validating makes the result independent of their order (eta_c_min and
    eta_c_max, say, may both move past each other's old value).
    """
    data = config.to_dict()
    for key, value in values.items():
        path = _resolve(key)
        node, template = data, config
        for attr in path[:-1]:
            if not isinstance(node.get(attr), dict):
                raise ValueError(f"unknown configuration key {key!r}")
            node, template = node[attr], getattr(template, attr)
        if path[-1] not in node or isinstance(node[path[-1]], dict):
            raise ValueError(f"unknown configuration key {key!r}")
        node[path[-1]] = _parse_like(getattr(template, path[-1]), value, key)
    return RunConfig.from_dict(data)


def apply_overrides(config: RunConfig, assignments: list[str]) -> RunConfig:
    """Apply ``key=value`` strings (``--set``)."""
    values: dict[str, str] = {}
    for item in assignments:
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"--set expects key=value, got {item!r}")
        values[key.strip()] = value.strip()
    return apply_values(config, values)


def load_toml(config: RunConfig, path: Path) -> RunConfig:
    """Apply a TOML file: tables ``[road]``, ``[sensors]``, ... or the nested form of
    ``summary.json``'s ``config`` (``[scenario.road]``, ...)."""
    try:
        data = tomllib.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ValueError(f"cannot read configuration file {str(path)!r}: {exc}") from None
    values: dict[str, Any] = {}

    def walk(prefix: str, table: dict) -> None:
        for name, value in table.items():
            key = f"{prefix}.{name}" if prefix else name
            if isinstance(value, dict):
                walk(key, value)
            elif not prefix:
                raise ValueError(f"{path}: {name!r} must be a table such as [road]")
            else:
                values[key] = value

    walk("", data)
    return apply_values(config, values)
