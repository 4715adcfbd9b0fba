"""Co-simulation of SUMO's traffic and our ego: one process, one libsumo simulation, one clock.

One tick advances the world by the SUMO step ``dt`` in a fixed order of phases:

    observe -> plan -> track -> integrate -> write back -> step SUMO -> check

- observe: noisy measurements of the ego and of perceived vehicles, Kalman-filtered;
- plan: every ``planner.replan_period`` the planner gets filtered estimates only;
- track: PID speed + lateral tracker turn the latest waypoints into (a, delta) every step, and
  the actuators apply it at their slew rates (``nnmpc.vehicle.Actuators``);
- integrate: the ego's true state z = [x, y, psi, v] advances by the kinematic bicycle model;
- write back: the true pose goes to SUMO with ``moveToXY(keepRoute=2)`` and the speed with
  ``setSpeed`` (speed and lane-change modes 0: SUMO never drives our ego, its followers see it);
- step SUMO: the cooperativeness layer commands yielding drivers, then ``simulationStep``;
- check: collisions from true geometry (and SUMO's own report), goal, time limit.

One clock, SUMO's: the state a step leaves is at the step's time t (``sumo_state_time``; the
vehicles departing at 0 are at t = 0), and ``trajectories.parquet``, ``ego.parquet`` (the ego's
state at t, the command applied from t), ``plans.parquet``, ``fcd.xml`` and every time in
``summary.json`` use it.

Calling a phase out of order raises ``RuntimeError``.  With a planner whose ``drives_ego`` is
False, SUMO drives the ego and track / integrate / write back do nothing.
"""

from __future__ import annotations

import enum
import math
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import libsumo
import numpy as np
import sumo

from cosim.config import RunConfig
from cosim.cooperation import CooperationLayer
from cosim.metrics import comfort_metrics, ride_metrics, time_to_merge
from cosim.sensors import NoisySensors, TrackBank, make_ego_estimator
from cosim.traffic import RoadGeometry, TrafficState
from cosim.versions import versions
from nnmpc.geometry import Polyline, box_corners, boxes_on_road, boxes_overlap, norm2
from nnmpc.interface import (
    AgentEstimate,
    Planner,
    PlannerInput,
    PlannerOutput,
    PlanRecord,
    RoadContext,
)
from nnmpc.tracking import TrackerParams, WaypointTracker
from nnmpc.vehicle import (
    Actuators,
    BicycleParams,
    bicycle_step,
    clip_input,
    steering_for_yaw_rate,
)
from sumo_scenarios import BROKEN_ID, EGO_ID, ScenarioFiles, build, frames

_VARS = (
    libsumo.constants.VAR_POSITION,
    libsumo.constants.VAR_ANGLE,
    libsumo.constants.VAR_SPEED,
    libsumo.constants.VAR_LENGTH,
    libsumo.constants.VAR_WIDTH,
)
TRACK_TIMEOUT = 1.0  # [s] a track not perceived this long is dropped
GOAL_TOLERANCE = 0.0  # [m] the ego's centre must reach the goal's arc length
ROAD_EDGE_TOLERANCE = 0.3  # [m] the ego's body may overhang the outer lanes' edges this much
ROAD_EDGE_ID = "road-edge"  # the party of a collision with the edge of the road
LANE_HOLD_OFFSET = 0.3  # [m] SUMO's ego counts as settled in the target lane this near its centre


class Phase(enum.IntEnum):
    OBSERVE = 0
    PLAN = 1
    TRACK = 2
    INTEGRATE = 3
    WRITE_BACK = 4
    STEP_SUMO = 5
    CHECK = 6


_active_simulation: Simulation | None = None  # libsumo runs one simulation per process


class History:
    """The last ``maxlen`` positions (2,) [m] appended, read as one (n, 2) array, oldest first.

    Each sample is written twice, at ``k`` and ``k + maxlen`` of a (2 maxlen, 2) buffer, so
    that the last ``maxlen`` are always one contiguous slice: reading costs one copy, not one
    conversion per sample (``np.array`` of a deque of 60 rows took most of a planning input).
    """

    def __init__(self, maxlen: int) -> None:
        self.maxlen = maxlen
        self._buf = np.empty((2 * maxlen, 2))
        self._n = 0

    def append(self, xy: np.ndarray) -> None:
        k = self._n % self.maxlen
        self._buf[k] = self._buf[k + self.maxlen] = xy
        self._n += 1

    def __len__(self) -> int:
        return min(self._n, self.maxlen)

    def array(self) -> np.ndarray:
        """A copy of the samples held, (len(self), 2), oldest first."""
        if self._n <= self.maxlen:
            return self._buf[: self._n].copy()
        k = self._n % self.maxlen
        return self._buf[k : k + self.maxlen].copy()


@dataclass
class _Track:
    """What the ego knows of a perceived vehicle besides its filter (``Simulation.track_bank``)."""

    length: float
    width: float
    last_seen: float
    history: History


class Simulation:
    """A co-simulation of ``config``'s scenario with ``planner`` driving the ego."""

    def __init__(
        self,
        config: RunConfig,
        planner: Planner,
        files: ScenarioFiles | None = None,
        fcd_file: Path | None = None,
        vehicle: BicycleParams | None = None,
    ) -> None:
        self.config = config
        self.planner = planner
        self.files = files or build(config.scenario)
        self.fcd_file = fcd_file
        self.vehicle = vehicle or BicycleParams()
        self.dt = config.sim.step_length
        paper_control = config.planner.tracker == "one-step"
        self.tracker = WaypointTracker(
            self.vehicle, TrackerParams.paper() if paper_control else TrackerParams()
        )
        seed = config.scenario.seed
        self.sensors = NoisySensors(config.sensors, np.random.default_rng([seed, 1]))
        self._coop_rng = np.random.default_rng([seed, 2])
        self._phase = Phase.CHECK
        self._started = False
        self.outcome: str | None = None
        self.detail = ""
        self.t = 0.0
        self.steps = 0
        self.collided_with: list[str] = []
        self.collisions: list[dict] = []
        self.sumo_collisions: list[dict] = []
        self.ego_rows: list[dict] = []
        self.plan_records: list[tuple[float, PlanRecord]] = []  # (t, what the planner weighed)
        self._traj: list[tuple] = []
        self.completion_time: float | None = None
        self.tracks: dict[str, _Track] = {}
        self.track_bank = TrackBank(self.sensors, self.dt)
        self._ego_lane_held = False
        self._off_road = False
        self._ego_arrived = False  # SUMO's driver took the ego to the end of its route

    # -- lifecycle ---------------------------------------------------------------------------

    def __enter__(self) -> Simulation:
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def start(self) -> None:
        global _active_simulation
        if _active_simulation is not None:
            raise RuntimeError("a libsumo simulation is already running in this process")
        cfg = self.config
        cmd = [
            str(Path(sumo.SUMO_HOME) / "bin" / "sumo"),
            "--net-file", str(self.files.net_file),
            "--route-files", str(self.files.route_file),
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
        libsumo.start(cmd)
        _active_simulation = self
        self._started = True
        try:
            self._setup()
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        global _active_simulation
        if self._started:
            self._started = False
            _active_simulation = None
            libsumo.close()

    def _setup(self) -> None:
        layout = self.files.layout
        lanes = []
        for chain in layout["chains"]:
            pts = np.concatenate([np.asarray(libsumo.lane.getShape(lid)) for lid in chain["lanes"]])
            lanes.append(Polyline(pts))
        self.road = RoadGeometry(tuple(lanes), float(layout["lane_width"]))
        src, tgt = layout["source_index"], layout["target_index"]
        self.source, self.target = src, tgt
        self.coop = CooperationLayer(self.road, src, tgt, self.config.sim, self._coop_rng)
        libsumo.simulationStep()  # inserts the vehicles that depart at t = 0
        self._handle_departures()
        for vid in (EGO_ID, BROKEN_ID):
            if vid not in libsumo.vehicle.getIDList():
                raise RuntimeError(f"SUMO did not insert {vid!r}")
        self.state = self._snapshot()
        # The dead end is the broken car's rear, the goal the generator's point on the target
        # lane; both as SUMO places them (true geometry, bends included).
        b = self.state.index(BROKEN_ID)
        heading = float(self.state.psi[b])
        rear = self.state.xy[b] - 0.5 * self.state.length[b] * np.array(
            [np.cos(heading), np.sin(heading)]
        )
        goal = np.array(layout["goal_xy"], dtype=float)
        self.goal_s = float(lanes[tgt].project(goal[None])[0][0])
        self.context = RoadContext(
            lanes=tuple(lanes),
            source=src,
            target=tgt,
            lane_width=self.road.lane_width,
            dead_end=rear,
            road_heading=heading,
            goal=goal,
        )
        if self.planner.drives_ego:
            libsumo.vehicle.setSpeedMode(EGO_ID, 0)
            libsumo.vehicle.setLaneChangeMode(EGO_ID, 0)
        else:
            libsumo.vehicle.setMaxSpeed(EGO_ID, self.config.planner.v_ref)
        i = self.state.index(EGO_ID)
        self.z_true = np.array([*self.state.xy[i], self.state.psi[i], self.state.v[i]])
        self._z_now = self.z_true.copy()
        first_fix = self.sensors.ego(self.z_true)
        src_line = lanes[src]
        lane_psi = float(src_line.heading_at(src_line.project(first_fix[None, :2])[0])[0])
        self.ego_filter = make_ego_estimator(
            self.config.sensors.ego_filter,
            first_fix,
            self.vehicle,
            self.sensors,
            (lane_psi, self.config.sensors.heading_prior_std),
        )
        self.ego_history = History(self.config.sensors.history)
        self.u = np.zeros(2)
        self.actuators = Actuators(self.vehicle)
        self.plan_out: PlannerOutput | None = None
        self.plan_t = -math.inf
        self._next_plan_t = self.state.t
        self.t = self.state.t

    def _handle_departures(self) -> None:
        for vid in libsumo.simulation.getDepartedIDList():
            libsumo.vehicle.subscribe(vid, _VARS)
            if vid in (EGO_ID, BROKEN_ID):
                continue
            eta_c = libsumo.vehicle.getParameter(vid, "eta_c")
            eta_p = libsumo.vehicle.getParameter(vid, "eta_p")
            self.coop.register(
                vid, float(eta_c or 0.0), float(eta_p or 0.0), libsumo.vehicle.getMinGap(vid)
            )
        arrived = set(libsumo.simulation.getArrivedIDList())
        self._ego_arrived |= EGO_ID in arrived
        for vid in arrived:
            self.coop.forget(vid)
        self._forget_tracks(arrived)

    def _forget_tracks(self, ids: set[str]) -> None:
        """Drop the tracks (and their filters) of vehicles ``ids``, where there are any."""
        gone = ids & self.tracks.keys()
        for vid in gone:
            del self.tracks[vid]
        if gone:
            self.track_bank.remove(gone)

    def _snapshot(self) -> TrafficState:
        res = libsumo.vehicle.getAllSubscriptionResults()
        ids = sorted(res)
        pos_var, angle_var, speed_var, length_var, width_var = _VARS
        rows = []
        for vid in ids:
            r = res[vid]
            pos = r[pos_var]
            rows.append((pos[0], pos[1], r[angle_var], r[speed_var], r[length_var], r[width_var]))
        arr = np.array(rows, dtype=float).reshape(-1, 6)
        width = arr[:, 5]
        psi = frames.nav_deg_to_heading(arr[:, 2])
        cx, cy = frames.front_to_centre(arr[:, 0], arr[:, 1], psi, arr[:, 4])
        return TrafficState.build(
            sumo_state_time(),
            ids,
            np.column_stack([cx, cy]),
            psi,
            arr[:, 3],
            arr[:, 4],
            width,
            self.road,
        )

    # -- the tick ------------------------------------------------------------------------------

    def _enter(self, phase: Phase) -> None:
        expected = Phase((self._phase + 1) % len(Phase))
        if phase is not expected:
            raise RuntimeError(f"phase {phase.name} called out of order: expected {expected.name}")
        if not self._started:
            raise RuntimeError("the simulation is not running")
        self._phase = phase

    def tick(self) -> None:
        """One SUMO step through every phase in order."""
        self.observe()
        self.plan()
        self.track()
        self.integrate()
        self.write_back()
        self.step_sumo()
        self.check()

    def observe(self) -> None:
        self._enter(Phase.OBSERVE)
        self._log_traffic(self.state)
        if self.steps > 0:
            self.ego_filter.predict(self.u, self.dt)
        self.ego_filter.update(self.sensors.ego(self.z_true))
        est = self.ego_filter.state
        self.ego_history.append(est[:2])
        st = self.state
        i_ego = st.index(EGO_ID)
        dist = norm2(st.xy - st.xy[i_ego])
        seen = np.flatnonzero(dist <= self.config.sensors.range)
        seen = seen[seen != i_ego]
        meas = self.sensors.others(st.xy[seen, 0], st.xy[seen, 1], st.psi[seen])
        bank = self.track_bank
        known = np.array([st.ids[k] in bank.row for k in seen], dtype=bool)
        for k, m in zip(seen[~known], meas[~known], strict=True):
            vid = st.ids[k]
            bank.add(vid, m)
            self.tracks[vid] = _Track(
                float(st.length[k]), float(st.width[k]), st.t,
                History(self.config.sensors.history),
            )  # fmt: skip
        rows = np.array([bank.row[st.ids[k]] for k in seen[known]], dtype=int)
        bank.step(rows, meas[known])
        for k in seen:
            vid = st.ids[k]
            track = self.tracks[vid]
            track.last_seen = st.t
            track.history.append(bank.x[bank.row[vid], :2])
        self._forget_tracks(
            {v for v, tr in self.tracks.items() if st.t - tr.last_seen > TRACK_TIMEOUT}
        )

    def current_tracks(self) -> tuple[list[str], np.ndarray]:
        """The vehicles perceived at this tick: their ids and filtered (x, y, psi, v) (n, 4)."""
        now = [vid for vid, tr in self.tracks.items() if tr.last_seen >= self.state.t]
        return now, self.track_bank.pose_speed(np.array([self.track_bank.row[v] for v in now], int))

    def planner_input(self) -> PlannerInput:
        """What the planner sees now: filtered estimates only."""
        x, y, psi, v = (
            self.tracker.anchor(self.ego_filter.state, self.u, self.dt)
            if self.planner.drives_ego
            else self.ego_filter.state
        )
        ego = AgentEstimate(
            EGO_ID, float(x), float(y), float(psi), float(max(v, 0.0)),
            self.vehicle.length, self.vehicle.width, self.ego_history.array(),
        )  # fmt: skip
        now, poses = self.current_tracks()
        agents = []
        for vid, (ax, ay, apsi, av) in zip(now, poses.tolist(), strict=True):
            tr = self.tracks[vid]
            agents.append(
                AgentEstimate(vid, ax, ay, apsi, av, tr.length, tr.width, tr.history.array())
            )
        return PlannerInput(
            self.state.t, ego, tuple(agents), self.context, self.dt, ego_command=self.u.copy()
        )

    def plan(self) -> None:
        self._enter(Phase.PLAN)
        self._replanned = False
        if self.state.t + 1e-9 >= self._next_plan_t:
            inp = self._plan_input = self.planner_input()
            out = self.planner.plan(inp)
            if not self.planner.drives_ego or np.all(np.isfinite(out.waypoints)):
                self.plan_out = out
            else:  # a broken plan never crashes a run: stop in place
                stop = np.tile([inp.ego.x, inp.ego.y, 0.0], (1, 1))
                self.plan_out = PlannerOutput(
                    stop, out.waypoint_dt, "fallback", {"fallback": "non-finite plan"}
                )
            self.plan_t = self.state.t
            if self.plan_out.record is not None:
                self.plan_records.append((self.state.t, self.plan_out.record))
            self._next_plan_t += self.planner.replan_period
            self._replanned = True

    def track(self, command: np.ndarray | None = None, emergency: bool | None = None) -> None:
        """The trackers' command for the current plan through the actuators; or ``command``
        (a [m/s^2], delta [rad]) from outside instead (the Gymnasium environment,
        ``cosim.env``): clipped to the bicycle's bounds, the emergency brake's faster build-up
        engaged when ``emergency`` says so, or (None) when it asks for more than the service
        brake (a < ``a_min``)."""
        self._enter(Phase.TRACK)
        if not self.planner.drives_ego:
            return
        if command is None:
            cmd, emergency = self.tracked_command()
        else:
            cmd = clip_input(np.asarray(command, dtype=float), self.vehicle, emergency=True)
            if emergency is None:
                emergency = bool(cmd[0] < self.vehicle.a_min)
        standing = self.z_true[3] <= 0.0  # the wheel-speed sensor knows this exactly
        self.u = self.actuators.apply(cmd, self.dt, emergency=emergency, standing=standing)

    def tracked_command(self) -> tuple[np.ndarray, bool]:
        """The trackers' (a, delta) (2,) for the current plan, clipped (the emergency brake
        admitted), and whether it is an emergency (the planner found nothing safe: "brake").
        Once per tick, after ``plan``: the trackers keep state from call to call."""
        # A new plan is tracked from where it starts; between plans the tracker dead-reckons.
        if self._replanned:
            ego = self._plan_input.ego
        else:
            x, y, psi, v = self.ego_filter.state
            ego = AgentEstimate(EGO_ID, float(x), float(y), float(psi), float(max(v, 0.0)))
        a, delta = self.tracker.command(
            self.state.t, ego, self.plan_out, self.plan_t, self.dt, applied=self.u
        )
        cmd = clip_input(np.array([a, delta]), self.vehicle, emergency=True)
        return cmd, self.plan_out.intention == "brake"

    def integrate(self) -> None:
        self._enter(Phase.INTEGRATE)
        self._z_now = self.z_true.copy()  # the ego's row at t logs its state at t
        if self.planner.drives_ego:
            self.z_true = bicycle_step(self.z_true, self.u, self.dt, self.vehicle)

    def write_back(self) -> None:
        self._enter(Phase.WRITE_BACK)
        if not self.planner.drives_ego:
            return
        x, y, psi, v = self.z_true
        veh = self.vehicle
        road = self.road
        if not boxes_on_road(
            road.lanes, road.lane_width, x, y, psi, veh.length, veh.width, ROAD_EDGE_TOLERANCE
        )[0]:
            # Off the road: a crash into its edge.  (SUMO cannot hold a vehicle there either:
            # libsumo 1.28 aborts when a moved vehicle's front leaves the outer lane.)
            self._off_road = True
            return
        fx, fy = frames.centre_to_front(x, y, psi, self.vehicle.length)
        libsumo.vehicle.moveToXY(
            EGO_ID, "", -1, fx, fy, frames.heading_to_nav_deg(psi), keepRoute=2
        )
        libsumo.vehicle.setSpeed(EGO_ID, float(v))

    def step_sumo(self) -> None:
        self._enter(Phase.STEP_SUMO)
        st = self.state
        self.coop.apply(st, self.coop.mergers(st, EGO_ID, {BROKEN_ID}))
        self._log_ego(st)
        libsumo.simulationStep()
        self.steps += 1
        self._handle_departures()
        for c in libsumo.simulation.getCollisions():
            self.sumo_collisions.append(
                {
                    "t": sumo_state_time(),
                    "collider": c.collider,
                    "victim": c.victim,
                    "type": c.type,
                }
            )
        self.state = self._snapshot()
        self.t = self.state.t
        if EGO_ID in self.state.ids and not self.planner.drives_ego:
            i = self.state.index(EGO_ID)
            settled = abs(self.state.d[i, self.target]) < LANE_HOLD_OFFSET
            if settled and not self._ego_lane_held:
                # Once merged, SUMO's ego keeps the target lane (else keepRight / speed gain take
                # it back into the free lane past the broken car before the goal).  Only once it
                # is centred: a sublane change frozen half-way leaves it blocked by the broken car.
                libsumo.vehicle.setLaneChangeMode(EGO_ID, 0)
                self._ego_lane_held = True
            psi_prev = self.z_true[2]
            self.z_true = np.array([*self.state.xy[i], self.state.psi[i], self.state.v[i]])
            yaw_rate = (
                float((self.z_true[2] - psi_prev + math.pi) % (2 * math.pi) - math.pi) / self.dt
            )
            self.u = np.array(
                [
                    libsumo.vehicle.getAcceleration(EGO_ID),
                    steering_for_yaw_rate(yaw_rate, self.z_true[3], self.vehicle),
                ]
            )

    def check(self) -> None:
        self._enter(Phase.CHECK)
        st = self.state
        if EGO_ID not in st.ids:
            if self._ego_arrived and not self.planner.drives_ego:
                # SUMO's own driver chose lanes that never led to the goal (passing a closed
                # lane on the other side, say): a result of the experiment, not a failure
                self.outcome = "timeout"
                self.detail = "SUMO's driver took the ego to the end of its route, not to the goal"
            else:
                self.outcome, self.detail = "error", "the ego left the SUMO simulation"
            return
        i = st.index(EGO_ID)
        ego_box = box_corners(*self.z_true[:3], self.vehicle.length, self.vehicle.width)[0]
        near = norm2(st.xy - self.z_true[:2]) < 8.0
        near[i] = False
        others = np.flatnonzero(near)
        if len(others):
            boxes = box_corners(
                st.xy[others, 0],
                st.xy[others, 1],
                st.psi[others],
                st.length[others],
                st.width[others],
            )
            hit = boxes_overlap(ego_box, boxes)
            for k in others[hit]:
                rel = st.xy[k] - self.z_true[:2]
                ahead = rel @ np.array([math.cos(self.z_true[2]), math.sin(self.z_true[2])]) > 0
                self.collisions.append(
                    {"t": st.t, "other": st.ids[k], "striker": EGO_ID if ahead else st.ids[k]}
                )
                if st.ids[k] not in self.collided_with:
                    self.collided_with.append(st.ids[k])
        if self._off_road and ROAD_EDGE_ID not in self.collided_with:
            self.collided_with.append(ROAD_EDGE_ID)
            self.collisions.append({"t": st.t, "other": ROAD_EDGE_ID, "striker": EGO_ID})
        if self.collided_with:
            self.outcome = "collision"
            return
        s_tgt = st.s[i, self.target]
        if st.lane[i] == self.target and s_tgt >= self.goal_s - GOAL_TOLERANCE:
            self.outcome = "success"
            self.completion_time = st.t
            return
        if st.t >= self.config.sim.time_limit - 1e-9:
            self.outcome = "timeout"

    # -- logs --------------------------------------------------------------------------------

    def _log_traffic(self, st: TrafficState) -> None:
        self._traj.append(
            (
                st.t,
                st.ids,
                st.xy.copy(),
                st.psi.copy(),
                st.v.copy(),
                st.length,
                st.width,
                st.lane.copy(),
            )
        )

    def _log_ego(self, st: TrafficState) -> None:
        est = self.ego_filter.state
        i = st.index(EGO_ID)
        row = {
            "t": st.t,
            "accel_cmd": float(self.u[0]),
            "steer_cmd": float(self.u[1]),
            "intention": self.plan_out.intention if self.plan_out else "",
            "replanned": self._replanned,
            "x_est": est[0], "y_est": est[1], "heading_est": est[2], "speed_est": est[3],
            "x_true": self._z_now[0], "y_true": self._z_now[1],
            "heading_true": self._z_now[2], "speed_true": self._z_now[3],
            "lane_index": int(st.lane[i]),
            "yielding_drivers": len(self.coop.yielding()),
            "yielding_ids": ",".join(sorted(self.coop.yielding())),
            "plan_ms": self.planner.last_step_ms if self._replanned else np.nan,
        }  # fmt: skip
        if self._replanned and self.plan_out is not None:
            for key, value in self.plan_out.diagnostics.items():
                row[f"diag_{key}"] = value
        self.ego_rows.append(row)

    # -- whole run -----------------------------------------------------------------------------

    def run(self, progress: Callable[[float], None] | None = None) -> None:
        """Tick until an outcome (success, collision, timeout, error); ``progress`` is called
        with the simulated time [s] once per simulated second."""
        shown = 0
        while self.outcome is None:
            self.tick()
            if progress is not None and self.steps * self.dt >= shown + 1.0 - 1e-9:
                shown = int(self.steps * self.dt + 1e-9)
                progress(self.steps * self.dt)
        self._log_traffic(self.state)

    def run_captured(self, progress: Callable[[float], None] | None = None) -> float:
        """Start, run and close; an exception ends the run in outcome ``error`` with its reason.

        Returns the wall time [s].  The logs so far stay available for the outputs.
        """
        t0 = time.perf_counter()
        try:
            with self:
                self.run(progress)
        except Exception as exc:
            interrupt = _interrupt_behind(exc)
            if interrupt is not None:  # Ctrl-C or SIGTERM inside compiled code: not a fault
                raise interrupt from None
            # the first line says what failed, the rest where (summary.json, the batch row)
            self.outcome = "error"
            self.detail = f"{type(exc).__name__}: {exc}\n{traceback.format_exc().rstrip()}"
        return time.perf_counter() - t0

    def summary(self, wall_time_s: float) -> dict:
        """The run's ``summary.json`` content."""
        ego = self.ego_rows
        t = np.array([r["t"] for r in ego])
        in_target = np.array([r["lane_index"] == self.target for r in ego], dtype=bool)
        accel = np.array([r["accel_cmd"] for r in ego])
        steer = np.array([r["steer_cmd"] for r in ego])
        step_ms = np.array(self.planner.step_ms) if self.planner.step_ms else np.array([np.nan])
        encounters = self.coop.encounters if hasattr(self, "coop") else []
        out = {
            "scenario": self.config.scenario.name,
            "planner": self.planner.name,
            "seed": self.config.scenario.seed,
            "outcome": self.outcome,
            "detail": self.detail,
            "completion_time_s": self.completion_time,
            "time_to_merge_s": time_to_merge(t, in_target) if self.outcome == "success" else None,
            "collided_with": list(self.collided_with),
            "collisions": self.collisions[:20],
            "sumo_collisions": [
                c for c in self.sumo_collisions if EGO_ID in (c["collider"], c["victim"])
            ][:20],
            "yield_encounters": len(encounters),
            "yield_encounters_yielded": sum(e.yields or e.forced for e in encounters),
        }
        out.update(comfort_metrics(accel, steer, self.dt, self.vehicle))
        out.update(ride_metrics(t, steer, accel))
        out.update(
            {
                "planner_step_ms_median": float(np.nanmedian(step_ms)),
                "planner_step_ms_p99": float(np.nanpercentile(step_ms, 99)),
                "sim_steps": self.steps,
                "sim_time_s": self.t,
                "wall_time_s": wall_time_s,
                **{f"version_{k}": v for k, v in versions().items()},
                "config": self.config.to_dict(),
            }
        )
        return out

    def trajectories(self):
        """One row per vehicle per step (true states), as a pandas DataFrame."""
        import pandas as pd

        cols = {
            k: []
            for k in (
                "t",
                "vehicle_id",
                "is_ego",
                "x",
                "y",
                "heading",
                "speed",
                "length",
                "width",
                "lane_index",
            )
        }
        for t, ids, xy, psi, v, length, width, lane in self._traj:
            n = len(ids)
            cols["t"].append(np.full(n, t))
            cols["vehicle_id"].append(np.array(ids, dtype=object))
            cols["is_ego"].append(np.array([vid == EGO_ID for vid in ids]))
            cols["x"].append(xy[:, 0])
            cols["y"].append(xy[:, 1])
            cols["heading"].append(psi)
            cols["speed"].append(v)
            cols["length"].append(length)
            cols["width"].append(width)
            cols["lane_index"].append(lane.astype(np.int64))
        df = pd.DataFrame({k: np.concatenate(v) if v else [] for k, v in cols.items()})
        df["vehicle_id"] = df["vehicle_id"].astype(str)
        return df

    def ego_log(self):
        import pandas as pd

        return pd.DataFrame(self.ego_rows)

    def plans_log(self):
        """What the planner weighed at every planning step (``plans.parquet``; pandas).

        One row per planning time ``t`` [s], ``candidate`` and horizon ``step`` (0 = now, one
        per ``step_dt`` [s]), ``kind`` "ego" (x, y [m], heading [rad], speed [m/s] of that
        candidate's planned state; ``feasible``, ``applied``) or "prediction" (the centre the
        predictor gave vehicle ``vehicle_id`` under the applied plan; steps from 1).  Empty for
        planners without such a record (keep-lane, sumo).
        """
        import pandas as pd

        cols = ("t", "kind", "candidate", "feasible", "applied", "vehicle_id", "step",
                "step_dt", "x", "y", "heading", "speed")  # fmt: skip
        parts = []
        for t, rec in self.plan_records:
            n_c, n1 = rec.states.shape[:2]
            ego = {
                "t": t, "kind": "ego", "candidate": np.repeat(rec.names, n1),
                "feasible": np.repeat(rec.feasible, n1),
                "applied": np.repeat(np.arange(n_c) == rec.applied, n1), "vehicle_id": EGO_ID,
                "step": np.tile(np.arange(n1), n_c), "step_dt": rec.dt,
                "x": rec.states[..., 0].ravel(), "y": rec.states[..., 1].ravel(),
                "heading": rec.states[..., 2].ravel(), "speed": rec.states[..., 3].ravel(),
            }  # fmt: skip
            parts.append(pd.DataFrame(ego))
            n, n_a = rec.predictions.shape[:2]
            if n_a:
                pred = {
                    "t": t, "kind": "prediction", "candidate": rec.names[rec.applied],
                    "feasible": bool(rec.feasible[rec.applied]), "applied": True,
                    "vehicle_id": np.tile(np.array(rec.agent_ids, dtype=object), n),
                    "step": np.repeat(np.arange(1, n + 1), n_a), "step_dt": rec.dt,
                    "x": rec.predictions[..., 0].ravel(), "y": rec.predictions[..., 1].ravel(),
                    "heading": np.nan, "speed": np.nan,
                }  # fmt: skip
                parts.append(pd.DataFrame(pred))
        if not parts:
            return pd.DataFrame({c: [] for c in cols})
        df = pd.concat(parts, ignore_index=True)[list(cols)]
        df["vehicle_id"] = df["vehicle_id"].astype(str)
        return df

    def ego_path(self, every_s: float = 0.5):
        """The ego's true path in the road frame, one row per ``every_s`` [s] (pandas).

        Columns ``t`` [s]; ``s`` [m] along the source lane, 0 at the dead end (negative before
        it); ``d`` [m] the lateral offset from the source lane's centre, positive towards the
        target lane.  Comparable across seeds and road shapes (the report's sample paths).
        """
        import pandas as pd

        if not self.ego_rows or not hasattr(self, "context"):
            return pd.DataFrame({"t": [], "s": [], "d": []})
        t = np.array([r["t"] for r in self.ego_rows])
        keep = np.r_[True, np.diff(np.floor((t - t[0]) / every_s + 1e-9)) > 0]
        keep[-1] = True
        xy = np.array([(r["x_true"], r["y_true"]) for r in self.ego_rows])[keep]
        s, d = self.context.road_frame(xy)
        return pd.DataFrame({"t": t[keep], "s": s, "d": d})


def sumo_state_time() -> float:
    """The time [s] of the state SUMO holds now: its clock less one step.  ``simulationStep``
    executes the step of the clock's time and then advances the clock; SUMO's outputs
    (``fcd.xml``) label the state it leaves with the step's time, and so do our logs, the
    planner's input and every time in ``summary.json`` (a vehicle departing at 0 is at t = 0)."""
    return round(libsumo.simulation.getTime() - libsumo.simulation.getDeltaT(), 6)


def _interrupt_behind(exc: BaseException) -> KeyboardInterrupt | None:
    """The Ctrl-C (or SIGTERM, ``cosim.usage.Terminated``) an exception was raised over, if any:
    a signal arriving inside a numba-compiled function surfaces as a ``SystemError`` whose
    cause is the ``KeyboardInterrupt``."""
    seen: set[int] = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None
