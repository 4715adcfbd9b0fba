"""Co-simulation of SUMO's traffic and our ego: one process, one libsumo simulation, one clock.

``Simulation`` is the loop; the parts it calls, once per tick and in this order, each stand
alone: the ego (``cosim.ego``: ``BicycleEgo`` driven by our planner or an agent, ``SumoEgo``
driven by SUMO), the SUMO bridge (``cosim.bridge``), the referee (``cosim.referee``), the
perception (``cosim.perception``), the planner (``nnmpc.interface.Planner``) and the recorder
(``cosim.recorder``).  ``start`` observes the first state and plans; then each ``step``:

    actuate -> advance -> write back -> step SUMO -> check -> (observe -> plan)

- actuate: the trackers' command for the current plan (PID speed + lateral tracker), or one
  given to ``step`` (the Gymnasium agent's), through the actuators at their slew rates;
- advance: the ego's true state z = [x, y, psi, v] moves by the kinematic bicycle model;
- write back: the true pose goes to SUMO (``moveToXY(keepRoute=2)``, ``setSpeed``);
- step SUMO: the cooperativeness layer commands the yielding drivers, the ego's row is logged,
  then SUMO steps (departures, arrivals, its own collision reports);
- check: collisions from true geometry, goal, time limit;
- observe: noisy measurements of the ego and of the vehicles in range through their filters
  (also at the run's end: the last state is logged);
- plan: every ``planner.replan_period`` the planner gets filtered estimates only.

One clock, SUMO's: the state a step leaves is at the step's time t (``sumo_state_time``; the
vehicles departing at 0 are at t = 0), and ``trajectories.parquet``, ``ego.parquet`` (the ego's
state at t, the command applied from t), ``plans.parquet``, ``fcd.xml`` and every time in
``summary.json`` use it.
"""

from __future__ import annotations

import math
import time
import traceback
from collections.abc import Callable
from pathlib import Path

import numpy as np

from cosim import ssm
from cosim.bridge import Departure, SumoBridge, SumoRefused
from cosim.config import RunConfig, tracker_params, vehicle_params
from cosim.cooperation import CooperationLayer
from cosim.ego import BicycleEgo, SumoEgo
from cosim.perception import GroundTruth, Perception
from cosim.recorder import Recorder
from cosim.referee import Referee
from cosim.traffic import RoadGeometry, TrafficState
from cosim.usage import raise_if_terminated
from nnmpc.geometry import box_corners, boxes_overlap
from nnmpc.interface import AgentEstimate, Planner, PlannerInput, PlannerOutput, RoadContext
from nnmpc.tracking import WaypointTracker
from sumo_scenarios import BROKEN_ID, EGO_ID, ScenarioFiles, TrafficSpec, build


def closure_context(st: TrafficState, lanes, source: int, target: int, lane_width: float,
                    goal_xy) -> RoadContext:  # fmt: skip
    """The road as the planners see it: the dead end is the broken car's rear, the goal the
    generator's point on the target lane; both as SUMO places them (true geometry, bends
    included)."""
    b = st.index(BROKEN_ID)
    heading = float(st.psi[b])
    rear = st.xy[b] - 0.5 * st.length[b] * np.array([np.cos(heading), np.sin(heading)])
    return RoadContext(
        lanes=lanes, source=source, target=target, lane_width=lane_width, dead_end=rear,
        road_heading=heading, goal=np.asarray(goal_xy, dtype=float),
    )  # fmt: skip


def _in_the_way(st: TrafficState) -> list[str]:
    """The vehicles whose boxes overlap the ego's or the broken car's at the start."""
    boxes = box_corners(st.xy[:, 0], st.xy[:, 1], st.psi, st.length, st.width)
    ours = [st.index(EGO_ID), st.index(BROKEN_ID)]
    hit = np.zeros(len(st.ids), dtype=bool)
    for i in ours:
        hit |= boxes_overlap(boxes[i], boxes)
    hit[ours] = False
    return [vid for vid, h in zip(st.ids, hit, strict=True) if h]


def _make_room(sim: Simulation, st: TrafficState) -> TrafficState:
    """``st`` without the drivers of a brought demand standing where the ego or the broken car
    is put at the start, taken off SUMO's road: the scenario's cars take their places (ours
    are never placed there)."""
    taken = _in_the_way(st) if sim.files.demand_files else []
    if not taken:
        return st
    sim.bridge.remove(taken)
    sim._traffic_changes([], set(taken))
    keep = np.array([vid not in taken for vid in st.ids])
    ids = [v for v, k in zip(st.ids, keep, strict=True) if k]
    return TrafficState.build(
        st.t, ids, st.xy[keep], st.psi[keep], st.v[keep], st.length[keep], st.width[keep], sim.road
    )


def _target_s(ctx: RoadContext, st: TrafficState) -> tuple[float, float]:
    """[m] along the target lane: the goal, and the broken car's front."""
    b = st.index(BROKEN_ID)
    front = ctx.dead_end + st.length[b] * np.array([np.cos(ctx.road_heading),
                                                     np.sin(ctx.road_heading)])  # fmt: skip
    s, _ = ctx.target_line.project(np.vstack([ctx.goal, front]))
    return float(s[0]), float(s[1])


def driver_traits(d: Departure, traffic: TrafficSpec, rng: np.random.Generator):
    """(eta_c, eta_p [m]) of a departed driver: its own, or for a brought demand's driver
    without them (NaN), drawn from the preset's ranges."""
    eta_c = rng.uniform(traffic.eta_c_min, traffic.eta_c_max) if np.isnan(d.eta_c) else d.eta_c
    eta_p = rng.uniform(traffic.eta_p_min, traffic.eta_p_max) if np.isnan(d.eta_p) else d.eta_p
    return eta_c, eta_p


class Simulation:
    """A co-simulation of ``config``'s scenario with ``planner`` driving the ego (or SUMO, for
    a planner whose ``drives_ego`` is False).  Every part exists from construction; the road,
    the traffic state and the cooperativeness layer once ``start`` has SUMO's geometry."""

    def __init__(
        self,
        config: RunConfig,
        planner: Planner,
        files: ScenarioFiles | None = None,
        fcd_file: Path | None = None,
    ) -> None:
        self.config = config
        self.planner = planner
        self.files = files or build(config.scenario)
        self.vehicle = vehicle_params(config)
        self.dt = config.sim.step_length
        seed = config.scenario.seed
        self.tracker = WaypointTracker(self.vehicle, tracker_params(config))
        self.bridge = SumoBridge(config, self.files, fcd_file)
        self.perception = (GroundTruth if config.sensors.truth else Perception)(
            config.sensors, self.vehicle, np.random.default_rng([seed, 1]), self.dt
        )
        self.ego = (
            BicycleEgo(self.vehicle, self.tracker)
            if planner.drives_ego
            else SumoEgo(self.vehicle, config.planner.v_ref)
        )
        self.source = int(self.files.layout["source_index"])
        self.target = int(self.files.layout["target_index"])
        self.referee = Referee(self.vehicle, config.sim.time_limit, self.target)
        self.recorder = Recorder()
        self._coop_rng = np.random.default_rng([seed, 2])
        self._traits_rng = np.random.default_rng([seed, 3])  # for a brought demand's drivers
        self.road: RoadGeometry | None = None
        self.context: RoadContext | None = None
        self.coop: CooperationLayer | None = None
        self.state: TrafficState | None = None
        self.t = 0.0
        self.steps = 0
        # the planning schedule, and the trackers' command for the current tick (made once)
        self.plan_out: PlannerOutput | None = None
        self.plan_t = -math.inf
        self._next_plan_t = 0.0
        self._replanned = False
        self._plan_input: PlannerInput | None = None
        self._command: tuple[np.ndarray, bool] | None = None

    @property
    def outcome(self) -> str | None:
        """None while running; then success, collision, timeout or error (``referee.detail``)."""
        return self.referee.outcome

    @property
    def z_true(self) -> np.ndarray:
        """The ego's true (x, y, psi, v) (4,), the array itself (tests stage it)."""
        return self.ego.z_true

    @property
    def u(self) -> np.ndarray:
        """The input (a [m/s^2], delta [rad]) applied since the last tick."""
        return self.ego.u

    # -- lifecycle ---------------------------------------------------------------------------

    def __enter__(self) -> Simulation:
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def start(self) -> None:
        """SUMO started and the traffic inserted; the road as SUMO has it; the first state
        observed and planned for."""
        self.bridge.start()
        try:
            self._setup()
            self._sense()
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        self.bridge.close()

    def _setup(self) -> None:
        lanes = self.bridge.chain_lines()
        self.road = RoadGeometry(lanes, float(self.files.layout["lane_width"]))
        self.coop = CooperationLayer(
            self.road, self.source, self.target, self.config.sim, self._coop_rng
        )
        self._traffic_changes(*self.bridge.warm_up())  # a brought demand before the begin
        self._traffic_changes(*self.bridge.step(first=True))  # inserts who departs at t = 0
        if missing := sorted({EGO_ID, BROKEN_ID} - set(self.bridge.present())):
            raise RuntimeError(f"SUMO did not insert {missing[0]!r}")
        self.bridge.size_ego(self.vehicle.length, self.vehicle.width)
        st = self.state = self.bridge.snapshot(self.road)
        st = self.state = _make_room(self, st)  # a brought driver where ours are put goes
        goal = self.bridge.to_map(self.files.layout["goal_xy"])[0]
        self.context = closure_context(st, lanes, self.source, self.target, self.road.lane_width,
                                       goal)  # fmt: skip
        # the goal and the broken car's front along the target lane, for the referee
        self.referee.goal_s, self.referee.closure_s = _target_s(self.context, st)
        self.planner.reset()
        self.planner.initialize(self.context)
        i = st.index(EGO_ID)
        self.ego.start(np.array([*st.xy[i], st.psi[i], st.v[i]]), self.bridge)
        self.perception.start(self.ego.z_true, lanes[self.source], st, i)
        self._next_plan_t = self.t = st.t

    def _traffic_changes(self, departed, arrived: set[str]) -> None:
        for d in departed:
            if d.vehicle_id not in (EGO_ID, BROKEN_ID):
                traits = driver_traits(d, self.config.scenario.traffic, self._traits_rng)
                self.coop.register(d.vehicle_id, *traits, d.min_gap)
        for vid in arrived:
            self.coop.forget(vid)
        self.perception.forget(arrived)

    # -- the tick ------------------------------------------------------------------------------

    def step(self, command: np.ndarray | None = None, emergency: bool | None = None) -> None:
        """One SUMO step.  ``command`` (a [m/s^2], delta [rad]) drives a ``BicycleEgo``
        instead of the trackers (clipped to the bicycle's bounds; the emergency brake's faster
        build-up when ``emergency`` says so or, None, when a < ``a_min``)."""
        if not self.bridge.running or self.outcome is not None:
            raise RuntimeError("the simulation is not running: start() it; a run ends once")
        if self.ego.drives:
            if command is None:
                command, emergency = self.planned_command()
            self.ego.actuate(command, emergency, self.dt)
        self.ego.advance(self.dt)
        self.ego.write_back(self.bridge, self.road)
        st = self.state
        self.coop.apply(st, self.coop.mergers(st, EGO_ID, {BROKEN_ID}))
        self.recorder.ego(
            st, self.u, self.perception.ego_estimate, self.ego.z_now, self.plan_out,
            self._replanned, self.coop.yielding(), self.planner.last_step_ms,
        )  # fmt: skip
        self._traffic_changes(*self.bridge.step())
        self.steps += 1
        self.state = self.bridge.snapshot(self.road)
        self.t = self.state.t
        self.ego.after_step(self.state, self.bridge, self.target, self.dt)
        self.referee.check(
            self.state, self.ego.z_true, self.ego.off_road,
            self.bridge.ego_arrived and not self.ego.drives,
        )  # fmt: skip
        if EGO_ID in self.state.ids:
            self._sense()
        else:  # the ego has left SUMO (an error, or SUMO's driver took it off): none to observe
            self.recorder.traffic(self.state)

    def _sense(self) -> None:
        """Observe the state (logged), then plan when the schedule says so and the run goes on."""
        st = self.state
        self.recorder.traffic(st)
        self.perception.observe(st, st.index(EGO_ID), self.ego.z_true, self.u)
        self._replanned, self._command = False, None
        if self.outcome is None and st.t + 1e-9 >= self._next_plan_t:
            inp = self._plan_input = self.planner_input()
            out = self.planner.plan(inp)
            if not self.ego.drives or np.all(np.isfinite(out.waypoints)):
                self.plan_out = out
            else:  # a broken plan never crashes a run: stop in place
                stop = np.tile([inp.ego.x, inp.ego.y, 0.0], (1, 1))
                self.plan_out = PlannerOutput(
                    stop, out.waypoint_dt, "fallback", {"fallback": "non-finite plan"}
                )
            self.plan_t = st.t
            self.recorder.plan(st.t, self.plan_out)
            self._next_plan_t += self.planner.replan_period
            self._replanned = True

    def planner_input(self) -> PlannerInput:
        """What the planner sees now: filtered estimates only."""
        x, y, psi, v = self.ego.planning_pose(self.perception.ego_estimate, self.dt)
        ego = AgentEstimate(
            EGO_ID, float(x), float(y), float(psi), float(max(v, 0.0)),
            self.vehicle.length, self.vehicle.width, self.perception.ego_history.array(),
        )  # fmt: skip
        agents = self.perception.agents(self.state.t)
        return PlannerInput(
            self.state.t, ego, agents, self.context, self.dt, ego_command=self.u.copy()
        )

    def planned_command(self) -> tuple[np.ndarray, bool]:
        """The trackers' (a, delta) (2,) for the current plan and whether it is an emergency
        (``BicycleEgo.tracked_command``); made once per tick, the trackers keep state."""
        if self._command is None:
            # A new plan is tracked from where it starts; between plans the tracker dead-reckons.
            if self._replanned:
                ego = self._plan_input.ego
            else:
                x, y, psi, v = self.perception.ego_estimate
                ego = AgentEstimate(EGO_ID, float(x), float(y), float(psi), float(max(v, 0.0)))
            self._command = self.ego.tracked_command(
                self.state.t, ego, self.plan_out, self.plan_t, self.dt, self._replanned
            )
        return self._command

    # -- whole run -----------------------------------------------------------------------------

    def run(self, progress: Callable[[float], None] | None = None) -> None:
        """Step until an outcome (success, collision, timeout, error); ``progress`` is called
        with the simulated time [s] once per simulated second."""
        shown = 0
        while self.outcome is None:
            self.step()
            raise_if_terminated()
            if progress is not None and self.steps * self.dt >= shown + 1.0 - 1e-9:
                shown = int(self.steps * self.dt + 1e-9)
                progress(self.steps * self.dt)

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
            # the first line says what failed, the rest where; SUMO's refusal is its one line
            self.referee.outcome = "error"
            where = "" if isinstance(exc, SumoRefused) else traceback.format_exc().rstrip()
            self.referee.detail = f"{type(exc).__name__}: {exc}\n{where}" if where else str(exc)
        return time.perf_counter() - t0

    def summary(self, wall_time_s: float) -> dict:
        """The run's ``summary.json`` content (``Recorder.summary``)."""
        encounters = self.coop.encounters if self.coop is not None else []
        mine = [c for c in self.bridge.collisions if EGO_ID in (c["collider"], c["victim"])]
        extra = {
            "sumo_collisions": mine[:20],
            **ssm.run_measures(self.bridge.ssm_conflicts, self.referee.collided_with),
            "yield_encounters": len(encounters),
            "yield_encounters_yielded": sum(e.yields or e.forced for e in encounters),
            "sim_steps": self.steps,
            "sim_time_s": self.t,
            "wall_time_s": wall_time_s,
        }
        return self.recorder.summary(
            self.config, self.planner, self.referee, self.vehicle, extra, road=self.context
        )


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
