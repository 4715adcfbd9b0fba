"""The NNMPC's candidates (paper §III-A, step 1 of ``nnmpc.nnmpc``): cubic spirals, rolled out.

Per planning step: a spiral to the target lane's centre per look-ahead (``target-<L>m``, one
candidate per speed rule of ``lane_change_speeds``), to the source lane shifted by each nudge
offset (``nudge-<o>m``), back to the source lane's centre (``source``), and the straight
``accelerate`` and ``decelerate``; every one rolled out at once with the bicycle model and the
actuators' slew rates (``nnmpc.kernels.rollout``).  The spirals are solved together, each warm
started from the last step's solution of the same name (``nnmpc.spiral``).
"""

from __future__ import annotations

import math

import numpy as np

from nnmpc import kernels
from nnmpc.evaluation import Candidate
from nnmpc.geometry import Polyline, wrap_angle
from nnmpc.interface import AgentEstimate, PlannerInput, RoadContext
from nnmpc.merge_first import merges_first, target_offsets
from nnmpc.params import NNMPCParams
from nnmpc.spiral import spiral_solver
from nnmpc.vehicle import BicycleParams, clamp1

STOP_MARGIN = 0.5  # [m] the speed profile stops this far before the terminal line
INTENTIONS = ("target", "nudge", "source", "accelerate", "decelerate")
# Every rollout speed rule, in the order of its acceleration column in ``kernels.rollout``.
RULE_COLUMNS = ("hold", "slower", "faster", "stop", "accelerate", "keep", "decelerate", "brake")


def steer_to_curvature(delta: float, vehicle: BicycleParams) -> float:
    beta = math.atan(vehicle.l_r / (vehicle.l_f + vehicle.l_r) * math.tan(delta))
    return math.sin(beta) / vehicle.l_r


def lane_curvature(lane: Polyline, s: np.ndarray, ds: float = 2.0) -> np.ndarray:
    """Curvature [1/m] of a lane centre line around arc lengths ``s`` (n,), by finite
    differences of its heading ``ds`` [m] either side -> (n,)."""
    return wrap_angle(lane.heading_at(s + ds) - lane.heading_at(s - ds)) / (2 * ds)


def terminal_line(road: RoadContext, p: NNMPCParams, vehicle: BicycleParams) -> float:
    """How far [m] before the dead end the terminal line crosses the source lane's centre
    (``nnmpc.safety.terminal_feasible``'s setback)."""
    if p.terminal_at_boundary:  # through the terminal point on the lane boundary
        return p.terminal_setback + road.lane_width / 2 / vehicle.delta_max
    return p.terminal_setback


def stand_s(road: RoadContext, p: NNMPCParams, vehicle: BicycleParams) -> float:
    """Where [m along the source lane] the ``stop`` rule stands: ``STOP_MARGIN`` before the
    terminal line, and ``wait_setback`` farther back with ``merge_first``."""
    back = STOP_MARGIN + (p.wait_setback if p.merge_first else 0.0)
    return road.dead_end_s - terminal_line(road, p, vehicle) - back


def offset_line(road: RoadContext, offset: float) -> Polyline:
    """The source lane's centre line shifted ``offset`` [m] towards the target lane."""
    src = road.source_line
    pts = src.points
    psi = src.heading_at(src.project(pts)[0])
    side = 1.0 if road.target > road.source else -1.0
    normal = side * np.column_stack([-np.sin(psi), np.cos(psi)])
    return Polyline(pts + offset * normal)


class CandidateMaker:
    """The candidates of each planning step; keeps the spirals' warm starts from step to step
    and, per step, the spirals' solve time (``spiral_ms``) and why some candidates were not
    made (``rejected``: name -> reason)."""

    def __init__(self, params: NNMPCParams, vehicle: BicycleParams) -> None:
        self.params = params
        self.vehicle = vehicle
        self.spiral = spiral_solver(vehicle.delta_max)
        self.warm: dict[str, np.ndarray] = {}
        self.spiral_ms = 0.0
        self.rejected: dict[str, str] = {}
        self._offset_lines: dict[float, Polyline] | None = None  # per road (initialize)

    def initialize(self, road: RoadContext) -> None:
        """The nudges' offset lines of ``road``; no warm start from another road."""
        self._offset_lines = {o: offset_line(road, o) for o in self.params.nudge_offsets}
        self.warm = {}

    def _spiral_ends(
        self, ego: AgentEstimate, requests: list[tuple[str, Polyline, float]]
    ) -> dict[str, tuple[np.ndarray, float] | None]:
        """Per request (name, lane, look-ahead): (end pose in the ego's frame (3,), end
        curvature) of the spiral to the lane's centre that far ahead of the ego's projection,
        or None when that end is behind the ego.  One set of lane queries per lane."""
        by_lane: dict[int, list[int]] = {}
        for i, (_, lane, _) in enumerate(requests):
            by_lane.setdefault(id(lane), []).append(i)
        c, s = math.cos(ego.psi), math.sin(ego.psi)
        ends: dict[str, tuple[np.ndarray, float] | None] = {}
        for idx in by_lane.values():
            lane = requests[idx[0]][1]
            s_end = float(lane.project(ego.xy)[0][0]) + np.array([requests[i][2] for i in idx])
            end_xy = lane.point_at(s_end)
            end_psi = lane.heading_at(s_end)
            kappa = lane_curvature(lane, s_end)
            for j, i in enumerate(idx):
                name = requests[i][0]
                rel = end_xy[j] - ego.xy
                local = np.array([
                    c * rel[0] + s * rel[1], -s * rel[0] + c * rel[1],
                    wrap_angle(float(end_psi[j]) - ego.psi),
                ])  # fmt: skip
                if local[0] <= 0.5:
                    self.rejected[name] = "spiral:end behind the ego"
                    ends[name] = None
                else:
                    ends[name] = (local, float(kappa[j]))
        return {name: ends[name] for name, _, _ in requests}

    def _solve_spirals(
        self, ego: AgentEstimate, u_prev: np.ndarray, requests: list[tuple[str, Polyline, float]]
    ):
        """Solutions (None where there is none) of the spirals ``requests`` = (name, lane,
        look-ahead), all warm-started from the last step's solution of the same name."""
        ends = self._spiral_ends(ego, requests)
        names = [name for name, end in ends.items() if end is not None]
        sols: dict[str, object] = dict.fromkeys(ends)
        if not names:
            return sols
        p0 = clamp1(float(steer_to_curvature(u_prev[1], self.vehicle)), -0.4, 0.4)
        solved = self.spiral.solve_many(
            np.array([ends[n][0] for n in names]),
            np.full(len(names), p0),
            np.array([ends[n][1] for n in names]),
            [self.warm.get(n) for n in names],
        )
        for name, sol in zip(names, solved, strict=True):
            self.spiral_ms += sol.solve_ms
            if not sol.success:
                self.warm.pop(name, None)
                self.rejected[name] = f"spiral:{sol.status}"
                continue
            self.warm[name] = np.array([sol.p[1], sol.p[2], sol.sf])
            sols[name] = sol
        return sols

    def make(self, inp: PlannerInput, u_prev: np.ndarray) -> list[Candidate]:
        """Every candidate of this planning step (intentions in ``INTENTIONS``), rolled out
        from the input ``u_prev`` = (a, delta) applied now."""
        p, road, ego = self.params, inp.road, inp.ego
        if self._offset_lines is None:  # not initialised on a road: this one
            self.initialize(road)
        self.spiral_ms = 0.0
        self.rejected = {}
        looks = p.lane_change_lookaheads
        if p.lane_change_min_lookahead > 0:
            room = road.dead_end_s - float(road.source_line.project(ego.xy[None])[0][0])
            looks = tuple(clamp1(room, p.lane_change_min_lookahead, look) for look in looks)
        targets = [
            (f"target-{name:g}m", road.target_line, look)
            for name, look in zip(p.lane_change_lookaheads, looks, strict=True)
        ]
        nudges = [
            (f"nudge-{offset:g}m", self._offset_lines[offset], p.source_lookahead)
            for offset in p.nudge_offsets
        ]
        sols = self._solve_spirals(
            ego, u_prev, [*targets, *nudges, ("source", road.source_line, p.source_lookahead)]
        )
        plans: list[tuple[str, str, object, str]] = []  # name, intention, spiral, speed rule
        rules = p.lane_change_speeds
        if merges_first(inp, self.params) and not target_offsets(inp, [])[1]:
            rules = (*rules, "decelerate")  # across: following a slower leader in the lane
        for name, _, _ in targets:
            if sols[name] is not None:
                plans += [(f"{name}-{r}", "target", sols[name], r) for r in rules]
        for name, _, _ in nudges:
            if sols[name] is not None:
                plans.append((name, "nudge", sols[name], "stop"))
        if sols["source"] is not None:
            plans.append(("source", "source", sols["source"], p.source_speed))
        plans.append(("accelerate", "accelerate", None, "accelerate"))
        plans.append(("decelerate", "decelerate", None, "decelerate"))
        controls, states = self.rollout(
            inp, u_prev, [pl[2] for pl in plans], [pl[3] for pl in plans]
        )
        return [
            Candidate(name, intention, controls[c], states[c])
            for c, (name, intention, _, _) in enumerate(plans)
        ]

    def rollout(self, inp: PlannerInput, u_prev: np.ndarray, spirals: list, rules: list[str]):
        """Controls (C, N, 2) and states (C, N+1, 4) of all candidates at once.

        Each control is reached at the end of its step, ramping from the previous one
        (``nnmpc.vehicle.ramp_step``).  A spiral candidate steers towards the spiral's
        curvature at the arc length the step ends at, then its end curvature; a constant
        candidate towards a straight wheel.
        Speed rules: ``hold`` (a = 0), ``faster`` (towards v_ref), ``slower`` (-accel),
        ``keep`` (the applied acceleration, a braking one ending at standstill),
        ``stop`` (v_ref, but able to stop at the terminal line), ``accelerate`` / ``decelerate``,
        ``brake`` (a_min at the emergency jerk, a straight wheel; the fallback).
        """
        p, veh, ego, src = self.params, self.vehicle, inp.ego, inp.road.source_line
        n_c, n = len(spirals), p.steps
        coef = np.zeros((n_c, 4))
        sf = np.full(n_c, np.inf)
        k_end = np.zeros(n_c)
        straight = np.ones(n_c, dtype=bool)
        for c, sol in enumerate(spirals):
            if sol is not None:
                coef[c] = sol.coefficients()
                sf[c], k_end[c], straight[c] = sol.sf, sol.p[3], False
        rule_idx = np.array([RULE_COLUMNS.index(r) for r in rules])
        s_stop = stand_s(inp.road, p, veh)
        rates = (veh.jerk_max, veh.steer_rate_max, veh.jerk_emergency)
        if not p.rollout_rate_limits:  # each control reached within its step (the emergency
            rates = (math.inf, math.inf, veh.jerk_emergency)  # brake's build-up is physics)
        ego_z = np.array([ego.x, ego.y, ego.psi, ego.v])
        if not np.isfinite(ego_z).all():  # no pose to plan from: brake where the last plan was
            ego_z = np.nan_to_num(ego_z, nan=0.0)
        return kernels.rollout(
            ego_z, np.asarray(u_prev, dtype=float), n, rule_idx, coef, sf, k_end,
            straight, src.arrays, s_stop, np.array([p.dt, p.v_ref, p.accel, p.decel]),
            np.array([veh.l_f, veh.l_r, veh.a_min, veh.a_max, *rates[:2], veh.delta_max,
                      rates[2]]),
        )  # fmt: skip

    def brake(self, inp: PlannerInput, u_prev: np.ndarray) -> Candidate:
        """Maximum brake, zero steering, from the ego's estimate (paper Fig. 5)."""
        u, z = self.rollout(inp, u_prev, [None], ["brake"])
        return Candidate("brake", "brake", u[0], z[0])
