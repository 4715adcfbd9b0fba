"""Scenario specification: a lane-closure road, its traffic and its drivers.

All quantities are SI (m, s, m/s); the road heading is given in degrees because that is how
users think of it, and converted once where the geometry is built.

Geometry of a generated road: the reference line starts at the origin with heading theta and
constant curvature kappa (kappa = 0: straight), so a point at arc length s is

    x(s) = (sin(theta + kappa s) - sin theta) / kappa,
    y(s) = (cos theta - cos(theta + kappa s)) / kappa

(the limit kappa -> 0 is the straight line).  Lanes are numbered as SUMO numbers them: 0 is the
rightmost.  The source (closed) lane holds the ego and the broken car; the target lane is the one
to its left unless named.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, field

from sumo_scenarios.keys import NO_UNIT, param

VEHICLE_LENGTH = 4.0  # [m] every vehicle (half length h = 2)
VEHICLE_WIDTH = 1.8  # [m] every vehicle (half width w = 0.9)


def _check_range(name: str, value: float, lo: float | None = None, hi: float | None = None) -> None:
    """Raise ``ValueError`` naming ``name`` unless ``lo <= value <= hi`` and finite."""
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if lo is not None and value < lo:
        raise ValueError(f"{name} must be >= {lo}, got {value!r}")
    if hi is not None and value > hi:
        raise ValueError(f"{name} must be <= {hi}, got {value!r}")


def _paths(listed: str) -> list[str]:
    """The file names of a comma-separated list (SUMO's convention for its file options)."""
    return [p.strip() for p in listed.split(",") if p.strip()]


def _check_interval(name: str, lo: float, hi: float) -> None:
    if lo > hi:
        raise ValueError(f"{name}_min ({lo}) must not exceed {name}_max ({hi})")


KINDS = ("closure", "onramp")


@dataclass(frozen=True)
class RoadSpec:
    """Generated road: ``lanes`` parallel lanes of ``lane_width`` along the reference line."""

    length: float = param(
        300.0,
        "m",
        "length of the generated road; on a brought network, of the stretch that "
        "gets traffic (scenario.ego_start of it behind the ego's start)",
    )
    lanes: int = param(2, NO_UNIT, "number of parallel lanes")
    lane_width: float = param(3.2, "m", "width of every lane")
    heading_deg: float = param(0.0, "deg", "direction of the road at its start, CCW from +x")
    curvature: float = param(0.0, "1/m", "constant curvature of the road; positive bends left")
    speed_limit: float = param(
        13.89, "m/s", "lane speed limit; drivers' desired speeds are below it"
    )
    segment_length: float = param(100.0, "m", "the road is split into edges of about this length")
    accel_length: float = param(
        100.0, "m", "length of an on-ramp's acceleration lane (kind onramp)"
    )

    def __post_init__(self) -> None:
        _check_range("road.length", self.length, 100.0, 5000.0)
        if self.lanes not in (2, 3):
            raise ValueError(f"road.lanes must be 2 or 3, got {self.lanes!r}")
        _check_range("road.lane_width", self.lane_width, 2.5, 5.0)
        _check_range("road.heading_deg", self.heading_deg, -360.0, 360.0)
        # A tighter bend than this makes inner lanes degenerate within one lane width.
        _check_range("road.curvature", self.curvature, -0.02, 0.02)
        if abs(self.curvature) * self.length > 1.5 * math.pi:
            raise ValueError(
                f"road.curvature {self.curvature} bends the {self.length} m road by more than "
                "270 deg"
            )
        _check_range("road.speed_limit", self.speed_limit, 1.0, 50.0)
        _check_range("road.segment_length", self.segment_length, 20.0, 5000.0)
        _check_range("road.accel_length", self.accel_length, 20.0, 1000.0)


@dataclass(frozen=True)
class TrafficSpec:
    """Background traffic in the open lanes and its drivers' parameter distributions.

    Gaps are bumper to bumper.  ``headway`` is the centre of the IDM safe time headway tau,
    drawn from U(headway * (1 - headway_spread), headway * (1 + headway_spread)); the training
    family instead uses the paper's U(1, 2) by setting headway 1.5 and spread 1/3.
    """

    mean_gap: float = param(10.0, "m", "mean initial bumper-to-bumper gap in the open lanes")
    gap_std: float = param(1.0, "m", "standard deviation of the initial gaps (normal, clipped)")
    headway: float = param(1.75, "s", "centre of the drivers' IDM time headway")
    headway_spread: float = param(0.2, NO_UNIT, "relative half-width of the headway distribution")
    speed: float = param(3.0, "m/s", "initial speed of the traffic")
    desired_speed_min: float = param(
        2.0, "m/s", "lower end of the drivers' desired speed U(min, max)"
    )
    desired_speed_max: float = param(5.0, "m/s", "upper end of the drivers' desired speed")
    eta_c_min: float = param(
        0.6, NO_UNIT, "lower end of the cooperativeness eta_c ~ U(min, max) in [0, 1]"
    )
    eta_c_max: float = param(1.0, NO_UNIT, "upper end of the cooperativeness eta_c")
    eta_p_min: float = param(
        -0.15, "m", "lower end of the lateral perception range eta_p ~ U(min, max)"
    )
    eta_p_max: float = param(0.15, "m", "upper end of the lateral perception range eta_p")
    closed_lane_vehicles: bool = param(
        False, NO_UNIT, "SUMO-driven cars in the closed lane merge themselves (training)"
    )
    closed_lane_gap: float = param(25.0, "m", "mean gap of the closed lane's SUMO-driven cars")
    lane_changes: bool = param(
        False, NO_UNIT, "open-lane drivers change lanes for speed (SUMO's LC2013)"
    )

    def __post_init__(self) -> None:
        _check_range("traffic.mean_gap", self.mean_gap, 0.5, 200.0)
        _check_range("traffic.gap_std", self.gap_std, 0.0, 50.0)
        _check_range("traffic.headway", self.headway, 0.1, 10.0)
        _check_range("traffic.headway_spread", self.headway_spread, 0.0, 0.9)
        _check_range("traffic.speed", self.speed, 0.0, 40.0)
        _check_range("traffic.desired_speed_min", self.desired_speed_min, 0.1, 40.0)
        _check_range("traffic.desired_speed_max", self.desired_speed_max, 0.1, 40.0)
        _check_interval("traffic.desired_speed", self.desired_speed_min, self.desired_speed_max)
        _check_range("traffic.eta_c_min", self.eta_c_min, 0.0, 1.0)
        _check_range("traffic.eta_c_max", self.eta_c_max, 0.0, 1.0)
        _check_interval("traffic.eta_c", self.eta_c_min, self.eta_c_max)
        _check_range("traffic.eta_p_min", self.eta_p_min, -1.0, 1.0)
        _check_range("traffic.eta_p_max", self.eta_p_max, -1.0, 1.0)
        _check_interval("traffic.eta_p", self.eta_p_min, self.eta_p_max)
        _check_range("traffic.closed_lane_gap", self.closed_lane_gap, 1.0, 500.0)


@dataclass(frozen=True)
class ScenarioSpec:
    """One forced-merge scenario: road (generated or brought), closure, ego, goal, traffic.

    ``kind`` "closure" (generated road): the ego's centre starts ``ego_start`` metres along the
    source lane and the broken car stands ``ego_gap`` metres ahead of it (centre to centre).
    ``kind`` "onramp" (generated): a ramp joins the ``road.lanes``-lane road ``ego_start``
    metres along it as an acceleration lane (the source lane) that ends ``road.accel_length``
    metres later, where a standing car marks its end; the ego starts on the ramp ``ego_gap``
    metres before the acceleration lane begins, and the goal lies ``goal_offset - ego_gap``
    metres past the lane's end on the lane beside it (the target), as far past the dead end as
    for a closure.  Brought network
    (``net_file`` set): ``closed_lane_id`` is closed by a broken car ``closure_pos`` metres along
    that lane and the ego starts ``ego_gap`` metres before it.  The goal lies ``goal_offset``
    metres ahead of the ego start, on the target lane.
    """

    name: str = param("custom", NO_UNIT, "the scenario's name (a preset's, or your own label)")
    kind: str = param("closure", NO_UNIT, "generated road: closure (a broken car) or onramp")
    road: RoadSpec = field(default_factory=RoadSpec)
    traffic: TrafficSpec = field(default_factory=TrafficSpec)
    closed_lane: int = param(0, NO_UNIT, "lane index of the source (closed) lane, 0 the rightmost")
    target_lane: int = param(
        -1, NO_UNIT, "lane index of the target lane; -1: the lane left of the source"
    )
    ego_start: float = param(
        150.0,
        "m",
        "the ego's start (centre) along the source lane; on a brought network, "
        "how far behind it the traffic's stretch begins",
    )
    ego_gap: float = param(30.0, "m", "ego start to broken car, centre to centre")
    goal_offset: float = param(
        50.0, "m", "the goal's distance ahead of the ego start, on the target lane"
    )
    ego_speed: float = param(-1.0, "m/s", "initial ego speed; -1: the traffic's")
    seed: int = param(0, NO_UNIT, "random seed of the traffic, the drivers and the noise")
    net_file: str = param("", NO_UNIT, "a SUMO network (.net.xml) of your own; empty: generate one")
    closed_lane_id: str = param("", NO_UNIT, "SUMO lane id to close (brought network)")
    closure_pos: float = param(-1.0, "m", "where the broken car stands along closed_lane_id")
    target_lane_id: str = param(
        "", NO_UNIT, "SUMO lane id of the target lane; empty: the lane to the left"
    )
    routes_file: str = param(
        "",
        NO_UNIT,
        "with net_file: SUMO routes (vehicles, flows, trips) of your own, instead "
        "of the generated background traffic, several comma-separated; empty: generate it",
    )
    additional_files: str = param(
        "", NO_UNIT,
        "with net_file: SUMO additional files of your own (vTypes, routes, stops, ...), "
        "comma-separated, loaded before the routes",
    )  # fmt: skip
    begin: float = param(
        0.0, "s",
        "with routes_file: the SUMO time the run begins at (the ego departs then); the run's "
        "times count from it",
    )  # fmt: skip
    warmup: float = param(
        300.0, "s",
        "with begin > 0: how long SUMO runs the brought demand before the run begins, the "
        "broken car already standing",
    )  # fmt: skip
    max_demand: int = param(
        20000, NO_UNIT,
        "most vehicles a brought routes file may depart in its first hour (SUMO holds every "
        "pending insertion in memory: 1e9 of them took all 23 GB); raise it for a bigger one",
    )  # fmt: skip

    def __post_init__(self) -> None:
        _check_range("scenario.ego_gap", self.ego_gap, VEHICLE_LENGTH + 0.5, 500.0)
        _check_range("scenario.goal_offset", self.goal_offset, 5.0, 2000.0)
        if self.ego_speed != -1.0:
            _check_range("scenario.ego_speed", self.ego_speed, 0.0, 40.0)
        if type(self.max_demand) is not int or not 1 <= self.max_demand <= 10**7:
            raise ValueError(f"scenario.max_demand must be in [1, 1e7], got {self.max_demand!r}")
        if not 0 <= self.seed < 2**31:  # SUMO's --seed is a 32-bit int
            raise ValueError(f"scenario.seed must be in [0, 2^31), got {self.seed!r}")
        if self.kind not in KINDS:
            raise ValueError(f"scenario.kind must be one of {', '.join(KINDS)}, got {self.kind!r}")
        if self.routes_file and not self.net_file:
            raise ValueError("scenario.routes_file needs a brought network (net_file)")
        if self.additional_files and not self.net_file:
            raise ValueError("scenario.additional_files needs a brought network (net_file)")
        _check_range("scenario.begin", self.begin, 0.0, 1e7)
        _check_range("scenario.warmup", self.warmup, 0.0, 86400.0)
        if self.begin > 0 and not self.routes_file:
            raise ValueError(
                f"scenario.begin = {self.begin:g} s needs a brought routes file (routes_file): "
                "the generated traffic starts with the run"
            )
        if self.net_file:
            if self.kind != "closure":
                raise ValueError(
                    f"scenario.kind={self.kind} builds its own road; a brought network "
                    "(net_file) takes the default kind, closure"
                )
            if not self.closed_lane_id:
                raise ValueError("a brought network (net_file) needs closed_lane_id")
            _check_range("scenario.closure_pos", self.closure_pos, 0.0, 1e6)
            _check_range("scenario.ego_start", self.ego_start, 10.0, 1e6)
            if self.road.length - self.ego_start < self.goal_offset + VEHICLE_LENGTH:
                raise ValueError(
                    f"road.length {self.road.length} m - scenario.ego_start {self.ego_start} m "
                    f"leaves no traffic at the goal, {self.goal_offset} m ahead of the ego "
                    "(the stretch with traffic on a brought network)"
                )
            return
        _check_range("scenario.ego_start", self.ego_start, 10.0, 1e6)
        if self.kind == "onramp":
            self._check_onramp()
            return
        if not 0 <= self.closed_lane < self.road.lanes:
            raise ValueError(
                f"scenario.closed_lane must be a lane index in [0, {self.road.lanes - 1}], "
                f"got {self.closed_lane!r}"
            )
        target = self.resolved_target_lane
        if not 0 <= target < self.road.lanes or abs(target - self.closed_lane) != 1:
            raise ValueError(
                f"scenario.target_lane {target!r} must be a lane index next to the closed lane "
                f"{self.closed_lane} on a {self.road.lanes}-lane road"
            )
        end = self.ego_start + max(self.ego_gap, self.goal_offset) + VEHICLE_LENGTH
        if end > self.road.length - 5.0:
            raise ValueError(
                f"road.length {self.road.length} m is too short: scenario.ego_start "
                f"{self.ego_start} m + max(scenario.ego_gap, scenario.goal_offset) "
                f"{max(self.ego_gap, self.goal_offset)} m + {VEHICLE_LENGTH + 5.0:g} m needs "
                f"{end + 5.0:g} m"
            )

    def _check_onramp(self) -> None:
        if self.closed_lane != 0 or self.resolved_target_lane != 1:
            raise ValueError(
                "scenario.kind=onramp closes the acceleration lane (lane 0) towards lane 1: "
                f"leave scenario.closed_lane ({self.closed_lane}) and scenario.target_lane "
                f"({self.target_lane}) at their defaults"
            )
        if self.road.curvature != 0.0:
            raise ValueError(
                f"scenario.kind=onramp needs a straight road, got road.curvature "
                f"{self.road.curvature}"
            )
        past = self.goal_offset - self.ego_gap  # the goal, past the lane's end
        if past < 5.0:
            raise ValueError(
                f"scenario.kind=onramp puts the goal scenario.goal_offset - scenario.ego_gap "
                f"past the acceleration lane's end: {self.goal_offset:g} - {self.ego_gap:g} = "
                f"{past:g} m, at least 5 m needed"
            )
        need = self.ego_start + self.road.accel_length + past + VEHICLE_LENGTH + 5.0
        if need > self.road.length:
            raise ValueError(
                f"road.length {self.road.length} m is too short for the on-ramp: "
                f"scenario.ego_start {self.ego_start} m + road.accel_length "
                f"{self.road.accel_length} m + the goal's {past:g} m past it + "
                f"{VEHICLE_LENGTH + 5.0:g} m needs {need:g} m"
            )

    @property
    def resolved_target_lane(self) -> int:
        """Target lane index on a generated road (the lane to the left by default)."""
        return self.closed_lane + 1 if self.target_lane == -1 else self.target_lane

    @property
    def route_paths(self) -> list[str]:
        """The brought routes files (``routes_file``, comma-separated) in loading order."""
        return _paths(self.routes_file)

    @property
    def additional_paths(self) -> list[str]:
        """The brought additional files (``additional_files``, comma-separated)."""
        return _paths(self.additional_files)

    @property
    def warmup_begin(self) -> float:
        """[s] SUMO's start: ``warmup`` seconds before ``begin`` (not before 0); ``begin`` when
        the run begins at 0."""
        return max(0.0, self.begin - self.warmup) if self.begin > 0 else 0.0

    def to_dict(self) -> dict:
        return asdict(self)

    def digest(self) -> str:
        """Stable hash of everything that changes the generated SUMO files (cache key)."""
        payload = json.dumps(self.to_dict(), sort_keys=True)
        for path in (self.net_file, *self.route_paths, *self.additional_paths):  # contents too
            if path:
                with open(path, "rb") as f:
                    payload += hashlib.sha256(f.read()).hexdigest()
        return hashlib.sha256(payload.encode()).hexdigest()[:16]
