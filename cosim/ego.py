"""The ego vehicle, two ways: driven by us (``BicycleEgo``) or by SUMO (``SumoEgo``).

Both hold the ego's true state z = [x, y, psi, v] (centre [m], heading [rad], speed [m/s]) and
the input u = (a [m/s^2], delta [rad]) applied since the last tick, and answer the same four
calls of the tick: ``actuate`` (the command through the actuators), ``advance`` (the physics),
``write_back`` (into SUMO) and ``after_step`` (what SUMO did).

- ``BicycleEgo``: the planner's waypoints become (a, delta) through the trackers
  (``tracked_command``) or an outside command comes in (the Gymnasium agent); the actuators
  apply it at their slew rates; the kinematic bicycle moves z; the pose is written into SUMO
  (``moveToXY``), or, off the road, not written at all (a crash into the road's edge).
- ``SumoEgo``: SUMO's driver drives (a baseline, ``--planner sumo``); z is read back from SUMO
  and u reconstructed (SUMO's acceleration, the steering angle of its yaw rate).  Once centred
  in the target lane it keeps that lane.
"""

from __future__ import annotations

import math

import numpy as np

from cosim.bridge import SumoBridge
from cosim.traffic import RoadGeometry, TrafficState
from nnmpc.geometry import boxes_on_road
from nnmpc.interface import AgentEstimate, PlannerOutput
from nnmpc.tracking import WaypointTracker
from nnmpc.vehicle import (
    Actuators,
    BicycleParams,
    bicycle_step,
    clip_input,
    steering_for_yaw_rate,
)
from sumo_scenarios import EGO_ID

ROAD_EDGE_TOLERANCE = 0.3  # [m] the ego's body may overhang the outer lanes' edges this much
LANE_HOLD_OFFSET = 0.3  # [m] SUMO's ego counts as settled in the target lane this near its centre


class BicycleEgo:
    """The ego our planner drives: trackers -> actuators -> kinematic bicycle -> SUMO."""

    drives = True

    def __init__(self, vehicle: BicycleParams, tracker: WaypointTracker) -> None:
        self.vehicle = vehicle
        self.tracker = tracker
        self.actuators = Actuators(vehicle)
        self.z_true = np.zeros(4)
        self.z_now = np.zeros(4)  # z at the tick's time (the ego's log row at t)
        self.u = np.zeros(2)
        self.off_road = False

    def start(self, z: np.ndarray, bridge: SumoBridge) -> None:
        self.z_true = z
        self.z_now = z.copy()
        bridge.take_ego()

    def planning_pose(self, estimate: np.ndarray, dt: float) -> np.ndarray:
        """Where a new plan starts (x, y, psi, v): the trackers' anchor (``tracker.anchor``)."""
        return self.tracker.anchor(estimate, self.u, dt)

    def tracked_command(
        self, t: float, ego: AgentEstimate, plan: PlannerOutput, plan_t: float, dt: float,
        new_plan: bool,
    ) -> tuple[np.ndarray, bool]:  # fmt: skip
        """The trackers' (a, delta) (2,) for ``plan`` (made at ``plan_t``; ``new_plan``: just
        now) from ``ego`` at time ``t``, clipped (the emergency brake admitted), and whether it
        is an emergency (the planner found nothing safe: "brake").  Once per tick: the trackers
        keep state."""
        a, delta = self.tracker.command(t, ego, plan, plan_t, dt, applied=self.u, new_plan=new_plan)
        cmd = clip_input(np.array([a, delta]), self.vehicle, emergency=True)
        return cmd, plan.intention == "brake"

    def actuate(self, command: np.ndarray, emergency: bool | None, dt: float) -> None:
        """``command`` (a, delta) clipped to the bicycle's bounds through the actuators; the
        emergency brake's faster build-up engaged when ``emergency`` says so, or (None) when it
        asks for more than the service brake (a < ``a_min``)."""
        cmd = clip_input(np.asarray(command, dtype=float), self.vehicle, emergency=True)
        if emergency is None:
            emergency = bool(cmd[0] < self.vehicle.a_min)
        standing = self.z_true[3] <= 0.0  # the wheel-speed sensor knows this exactly
        self.u = self.actuators.apply(cmd, dt, emergency=emergency, standing=standing)

    def advance(self, dt: float) -> None:
        self.z_now = self.z_true.copy()
        self.z_true = bicycle_step(self.z_true, self.u, dt, self.vehicle)

    def write_back(self, bridge: SumoBridge, road: RoadGeometry) -> None:
        x, y, psi, v = self.z_true
        veh = self.vehicle
        if not boxes_on_road(
            road.lanes, road.lane_width, x, y, psi, veh.length, veh.width, ROAD_EDGE_TOLERANCE
        )[0]:
            # Off the road: a crash into its edge.  (SUMO cannot hold a vehicle there either:
            # libsumo 1.28 aborts when a moved vehicle's front leaves the outer lane.)
            self.off_road = True
            return
        bridge.move_ego(x, y, psi, v, veh.length)

    def after_step(self, st: TrafficState, bridge: SumoBridge, target: int, dt: float) -> None:
        """Nothing: SUMO moved the ego where we put it."""


class SumoEgo:
    """The ego SUMO's driver drives, at most ``v_max`` [m/s]; read back after every step."""

    drives = False
    off_road = False

    def __init__(self, vehicle: BicycleParams, v_max: float) -> None:
        self.vehicle = vehicle
        self.v_max = v_max
        self.z_true = np.zeros(4)
        self.z_now = np.zeros(4)
        self.u = np.zeros(2)
        self._lane_held = False

    def start(self, z: np.ndarray, bridge: SumoBridge) -> None:
        self.z_true = z
        self.z_now = z.copy()
        bridge.cap_ego_speed(self.v_max)

    def planning_pose(self, estimate: np.ndarray, dt: float) -> np.ndarray:
        return estimate

    def actuate(self, command: np.ndarray, emergency: bool | None, dt: float) -> None:
        """Nothing: SUMO's driver drives."""

    def advance(self, dt: float) -> None:
        self.z_now = self.z_true.copy()

    def write_back(self, bridge: SumoBridge, road: RoadGeometry) -> None:
        """Nothing: SUMO's driver drives."""

    def after_step(self, st: TrafficState, bridge: SumoBridge, target: int, dt: float) -> None:
        if EGO_ID not in st.ids:
            return
        i = st.index(EGO_ID)
        if not self._lane_held and abs(st.d[i, target]) < LANE_HOLD_OFFSET:
            # Once merged, SUMO's ego keeps the target lane (else keepRight / speed gain take it
            # back into the free lane past the broken car before the goal).  Only once it is
            # centred: a sublane change frozen half-way leaves it blocked by the broken car.
            bridge.hold_ego_lane()
            self._lane_held = True
        psi_prev = self.z_true[2]
        self.z_true = np.array([*st.xy[i], st.psi[i], st.v[i]])
        yaw_rate = float((self.z_true[2] - psi_prev + math.pi) % (2 * math.pi) - math.pi) / dt
        self.u = np.array(
            [
                bridge.ego_acceleration(),
                steering_for_yaw_rate(yaw_rate, self.z_true[3], self.vehicle),
            ]
        )
