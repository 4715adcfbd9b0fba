"""SUMO through libsumo: its lifecycle, what it reports each step, and the ego written into it.

The one module of the co-simulation that calls ``libsumo`` (besides the cooperativeness layer,
which commands SUMO's drivers).  SUMO's conventions stop here: a ``TrafficState`` holds centres
and headings in radians (``sumo_scenarios.frames``), and the ego is written back as SUMO wants
it, front bumper and navigational degrees, with ``moveToXY(keepRoute=2)`` and ``setSpeed``.
libsumo runs one simulation per process: starting a second one raises ``RuntimeError``.
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import libsumo
import numpy as np
import sumo

from cosim import ssm
from cosim.config import RunConfig
from cosim.length_map import LengthMap
from cosim.traffic import RoadGeometry, TrafficState
from nnmpc.geometry import Polyline
from sumo_scenarios import EGO_ID, ScenarioFiles, frames
from sumo_scenarios.length_map import shape_ratio

_VARS = (
    libsumo.constants.VAR_POSITION,
    libsumo.constants.VAR_ANGLE,
    libsumo.constants.VAR_SPEED,
    libsumo.constants.VAR_LENGTH,
    libsumo.constants.VAR_WIDTH,
)

_active: SumoBridge | None = None  # libsumo runs one simulation per process


class SumoRefused(ValueError):
    """SUMO refused to start the run (its reason in the message): bad input, reported in one
    line (``cosim run``: exit status 2; a batch: an ``error`` row with this line)."""


@dataclass(frozen=True)
class Departure:
    """A vehicle SUMO has just inserted, with its driver's parameters (``vType`` / ``param``)."""

    vehicle_id: str
    eta_c: float  # cooperativeness in [0, 1]; NaN if the vehicle has no such parameter
    eta_p: float  # perception range of the ego's intention [m]; NaN likewise
    min_gap: float  # [m]


def sumo_state_time() -> float:
    """The time [s] of the state SUMO holds now: its clock less one step.  ``simulationStep``
    executes the step of the clock's time and then advances the clock; SUMO's outputs
    (``fcd.xml``) label the state it leaves with the step's time, and so do our logs, the
    planner's input and every time in ``summary.json`` (a vehicle departing at 0 is at t = 0)."""
    return round(libsumo.simulation.getTime() - libsumo.simulation.getDeltaT(), 6)


def _drawn_length(shape) -> float:
    """[m] the length of a lane's drawn ``shape`` (its points)."""
    pts = np.asarray(shape, dtype=float).reshape(-1, 2)
    return float(np.sum(np.hypot(*np.diff(pts, axis=0).T)))


def close_active() -> None:
    """Close the libsumo simulation running in this process, if there is one: an environment's
    ``reset`` takes libsumo over from an earlier environment (whose next step then says so)."""
    if _active is not None:
        _active.close()


class SumoBridge:
    """One libsumo simulation of ``files`` (SUMO's options from ``config``), stepped by ``dt``."""

    def __init__(self, config: RunConfig, files: ScenarioFiles, fcd_file: Path | None) -> None:
        self.config = config
        self.files = files
        self.fcd_file = fcd_file
        self.dt = config.sim.step_length
        self.begin = config.scenario.begin  # [s] SUMO's time at the run's t = 0
        self.running = False
        self.ego_arrived = False  # SUMO's driver took the ego to the end of its route
        self.collisions: list[dict] = []  # SUMO's own collision reports
        # SUMO's SSM device's encounters of the ego (cosim.ssm), read when the simulation closes
        self.ssm_conflicts: list[tuple[str, str, float, float | None]] = []
        self._ssm_dir: Path | None = None
        # where lanes' lengths and shapes disagree, the map on which distances are SUMO's
        # (sumo_scenarios.length_map); None: SUMO's coordinates as they are
        self.length_map: LengthMap | None = None

    def start(self) -> None:
        global _active
        if _active is not None:
            raise RuntimeError("a libsumo simulation is already running in this process")
        cfg = self.config
        cmd = [
            str(Path(sumo.SUMO_HOME) / "bin" / "sumo"),
            "--net-file", str(self.files.net_file),
            "--route-files", ",".join(map(str, self.files.route_files)),
            *(["--additional-files", ",".join(map(str, self.files.additional_files))]
              if self.files.additional_files else []),
            *(["--begin", f"{cfg.scenario.warmup_begin:g}"] if cfg.scenario.begin > 0 else []),
            # a brought demand's backlog on the ego's edge would hold up the ego's insertion:
            # SUMO inserts an edge's vehicles in order unless eagerly
            *(["--eager-insert", "true"] if self.files.demand_files else []),
            "--step-length", str(self.dt),
            "--lateral-resolution", str(cfg.sim.lateral_resolution),
            "--seed", str(cfg.scenario.seed),
            "--collision.action", "warn",
            "--collision.check-junctions", "true",
            "--collision.mingap-factor", "0",
            "--time-to-teleport", "-1",
            "--no-step-log", "true",
            "--no-warnings", "true",
            "--duration-log.disable", "true",
        ]  # fmt: skip
        if self.fcd_file is not None:
            cmd += ["--fcd-output", str(self.fcd_file)]
        if cfg.sim.ssm:  # SUMO writes the device's file when the simulation closes
            self._ssm_dir = Path(tempfile.mkdtemp(prefix="cosim-ssm-"))
            cmd += ssm.sumo_options(self._ssm_dir / "ssm.xml", EGO_ID)
        try:
            libsumo.start(cmd)
        except libsumo.TraCIException as exc:  # SUMO's reason, not a fault of ours
            self._drop_ssm_dir()
            reason = (str(exc).strip().splitlines() or ["no reason given"])[0]
            raise SumoRefused(f"SUMO refused the run at start: {reason}") from None
        except BaseException:
            self._drop_ssm_dir()
            raise
        _active = self
        self.running = True
        self.length_map = self._length_map()

    def _length_map(self) -> LengthMap | None:
        """The length map along the source chain, if some edge of the layout needs one."""
        layout = self.files.layout
        ratio = {}  # edge -> its length over its lanes' mean drawn length
        for edge in {lid.rsplit("_", 1)[0] for c in layout["chains"] for lid in c["lanes"]}:
            lanes = [f"{edge}_{i}" for i in range(libsumo.edge.getLaneNumber(edge))]
            drawn = np.mean([_drawn_length(libsumo.lane.getShape(lid)) for lid in lanes])
            ratio[edge] = shape_ratio(float(drawn), libsumo.lane.getLength(lanes[0]))
        ref = layout["chains"][layout["source_index"]]
        ends = np.add(ref["offsets"], ref["lengths"])
        gaps = list(np.subtract(ref["offsets"][1:], ends[:-1]))
        return LengthMap.along(
            [np.asarray(libsumo.lane.getShape(lid)) for lid in ref["lanes"]],
            [ratio[lid.rsplit("_", 1)[0]] for lid in ref["lanes"]],
            gaps,
            list(ratio.values()),
        )

    def to_map(self, xy) -> np.ndarray:
        """World points (n, 2) [m] (SUMO's) on the map the run works on (see ``length_map``)."""
        xy = np.atleast_2d(np.asarray(xy, dtype=float))
        return xy if self.length_map is None else self.length_map.to_map(xy)[0]

    def close(self) -> None:
        global _active
        if self.running:
            self.running = False
            _active = None
            libsumo.close()
            if self._ssm_dir is not None:
                self.ssm_conflicts = ssm.read_conflicts(self._ssm_dir / "ssm.xml")
        self._drop_ssm_dir()

    def _drop_ssm_dir(self) -> None:
        if self._ssm_dir is not None:
            shutil.rmtree(self._ssm_dir, ignore_errors=True)
            self._ssm_dir = None

    def chain_lines(self) -> tuple[Polyline, ...]:
        """Each lane chain of the layout as one polyline of its lanes' shapes, as SUMO has them."""
        return tuple(
            Polyline(
                self.to_map(np.concatenate([libsumo.lane.getShape(lid) for lid in c["lanes"]]))
            )
            for c in self.files.layout["chains"]
        )

    def now(self) -> float:
        """[s] the time of the state SUMO holds, counted from the run's begin."""
        t = sumo_state_time()
        return round(t - self.begin, 6) if self.begin else t

    def warm_up(self) -> tuple[list[Departure], set[str]]:
        """SUMO run from its start up to the run's begin (``scenario.warmup``; nothing when the
        run begins at 0): the vehicles it inserted meanwhile and those that left."""
        departed, arrived = [], set()
        while libsumo.simulation.getTime() < self.begin - 1e-9:
            d, a = self.step(first=True)  # not our run yet: its collisions are not ours
            departed += d
            arrived |= a
        return [d for d in departed if d.vehicle_id not in arrived], arrived

    def step(self, first: bool = False) -> tuple[list[Departure], set[str]]:
        """One SUMO step: the vehicles it inserted and the ids of those that left.  SUMO's
        collisions are kept from the second step on (the ``first`` inserts the traffic)."""
        libsumo.simulationStep()
        departed = list(self._departures())
        arrived = set(libsumo.simulation.getArrivedIDList())
        self.ego_arrived |= EGO_ID in arrived
        for c in [] if first else libsumo.simulation.getCollisions():
            self.collisions.append(
                {"t": self.now(), "collider": c.collider, "victim": c.victim, "type": c.type}
            )
        return departed, arrived

    def _departures(self) -> Iterator[Departure]:
        for vid in libsumo.simulation.getDepartedIDList():
            libsumo.vehicle.subscribe(vid, _VARS)
            eta_c = libsumo.vehicle.getParameter(vid, "eta_c")
            eta_p = libsumo.vehicle.getParameter(vid, "eta_p")
            yield Departure(  # NaN: a driver of a brought demand, without our parameters
                vid, float(eta_c or "nan"), float(eta_p or "nan"), libsumo.vehicle.getMinGap(vid)
            )

    def remove(self, vehicle_ids: list[str]) -> None:
        """Take SUMO's vehicles ``vehicle_ids`` off the road."""
        for vid in vehicle_ids:
            libsumo.vehicle.unsubscribe(vid)  # a subscription would outlive the vehicle
            libsumo.vehicle.remove(vid)

    def present(self) -> list[str]:
        """The ids of the vehicles in the simulation now."""
        return list(libsumo.vehicle.getIDList())

    def snapshot(self, road: RoadGeometry) -> TrafficState:
        """Every vehicle's centre, heading [rad], speed and size now, in ``road``'s frame."""
        res = libsumo.vehicle.getAllSubscriptionResults()
        ids = sorted(res)
        pos_var, angle_var, speed_var, length_var, width_var = _VARS
        rows = []
        for vid in ids:
            r = res[vid]
            pos = r[pos_var]
            rows.append((pos[0], pos[1], r[angle_var], r[speed_var], r[length_var], r[width_var]))
        arr = np.array(rows, dtype=float).reshape(-1, 6)
        psi = frames.nav_deg_to_heading(arr[:, 2])
        if self.length_map is not None and len(arr):
            front, psi = self.length_map.to_map(arr[:, :2], psi)
            arr[:, :2] = front
        cx, cy = frames.front_to_centre(arr[:, 0], arr[:, 1], psi, arr[:, 4])
        return TrafficState.build(
            self.now(), ids, np.column_stack([cx, cy]), psi, arr[:, 3], arr[:, 4],
            arr[:, 5], road,
        )  # fmt: skip

    # -- the ego -------------------------------------------------------------------------------

    def size_ego(self, length: float, width: float) -> None:
        """The ego's length and width [m] in SUMO, so that its drivers keep clear of its real
        box (``vehicle.length`` / ``vehicle.width``); its front stays where SUMO put it."""
        if (length, width) != (
            libsumo.vehicle.getLength(EGO_ID), libsumo.vehicle.getWidth(EGO_ID)
        ):  # fmt: skip
            libsumo.vehicle.setLength(EGO_ID, length)
            libsumo.vehicle.setWidth(EGO_ID, width)
            libsumo.vehicle.subscribe(EGO_ID, _VARS)  # the next snapshot reads the new size

    def take_ego(self) -> None:
        """SUMO stops driving the ego (speed and lane-change modes 0); we move it."""
        libsumo.vehicle.setSpeedMode(EGO_ID, 0)
        libsumo.vehicle.setLaneChangeMode(EGO_ID, 0)

    def cap_ego_speed(self, v_max: float) -> None:
        """SUMO drives the ego, at most ``v_max`` [m/s]."""
        libsumo.vehicle.setMaxSpeed(EGO_ID, v_max)

    def hold_ego_lane(self) -> None:
        """SUMO's ego makes no more lane changes."""
        libsumo.vehicle.setLaneChangeMode(EGO_ID, 0)

    def ego_acceleration(self) -> float:
        return libsumo.vehicle.getAcceleration(EGO_ID)

    def move_ego(self, x: float, y: float, psi: float, v: float, length: float) -> None:
        """The ego's centre (x, y) [m], heading ``psi`` [rad] and speed ``v`` [m/s] into SUMO."""
        fx, fy = frames.centre_to_front(x, y, psi, length)
        if self.length_map is not None:
            front, heading = self.length_map.to_world(np.array([[fx, fy]]), np.array([psi]))
            (fx, fy), psi = front[0], float(heading[0])
        libsumo.vehicle.moveToXY(
            EGO_ID, "", -1, fx, fy, frames.heading_to_nav_deg(psi), keepRoute=2
        )
        libsumo.vehicle.setSpeed(EGO_ID, float(v))
