"""The NNMPC's parameters (``NNMPCParams``): costs, horizon, candidates, safety and the rules
of choice; ``nnmpc.profiles`` sets them per profile and extension."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

SPEED_RULES = ("hold", "faster", "slower", "keep")


@dataclass(frozen=True)
class NNMPCParams:
    """Planner parameters; defaults from the authors' public code where it gives them."""

    dt: float = 0.3  # [s] prediction / planning step
    horizon: float = 2.4  # [s] (8 steps)
    v_ref: float = 5.0  # [m/s]
    lambda_v: float = 3000.0
    lambda_div: float = 15000.0  # times 1 / (distance to the dead end [m])
    lambda_delta: float = 3000.0
    lambda_a: float = 1000.0
    lambda_ddelta: float = 3000.0
    lambda_da: float = 1000.0
    discount: float = 0.9
    eps_lng: float = 1.0  # [m] default buffer along the other vehicle's heading (front / rear)
    eps_lat: float = 0.3  # [m] across it (not in the paper; a nudge needs it below 0.5)
    ade_window: int = 8  # planning steps of real-time prediction error
    ade_cap: float = 1.5  # [m] upper bound of each part of the adaptive margin
    # [m] short / mid / long.  The 5 m path lets an ego that stands close behind the broken car
    # still turn out: (5, 8, 12) succeeded in 95 % of the 80 preset runs, (8, 12, 18) in 87.5 %.
    lane_change_lookaheads: tuple[float, ...] = (5.0, 8.0, 12.0)
    # [m] > 0: the paper profile's one lane-change spiral ends no farther ahead than the dead
    # end, and no nearer than this (a car standing before the dead end must turn out on a
    # shorter path than the 12 m one, which no terminal set admits from standstill)
    lane_change_min_lookahead: float = 0.0
    # Speed rules of the lane-change paths: change now at the current speed, move forward
    # (accelerate towards v_ref) and change, slow down and change (the paper's future work),
    # change at the acceleration applied now (no jerk: mean |jerk| 1.07 -> 0.91 m/s^3 on 80 runs).
    lane_change_speeds: tuple[str, ...] = ("hold", "faster", "slower", "keep")
    # Lateral offsets [m] from the source lane's centre towards the target lane: edge near the
    # boundary (zone B of the drivers there) and just across it (zone A).
    nudge_offsets: tuple[float, ...] = (0.5, 0.9)
    source_lookahead: float = 12.0  # [m]
    accel: float = 1.0  # [m/s^2] the accelerate intention, and speed tracking of spirals
    decel: float = 2.0  # [m/s^2] the decelerate intention, and the stop profile
    # [m] terminal line this far before the dead end: with slope delta_max, a terminal point
    # 2.5 m (centre) behind the broken car's rear needs 2 m of lateral displacement, clear of it.
    terminal_setback: float = 6.5
    # The paper profile's reading instead: the line through the terminal point on the target
    # lane's boundary, ``terminal_setback`` before the dead end (at least half the ego's length
    # plus the buffer, so that a car centred there clears the broken car's rear).
    terminal_at_boundary: bool = False
    # [m] Algorithm 1's loop condition: once the ego's centre is within this of the target
    # lane's centre, the NNMPC hands over to lane keeping in the target lane (0: never).
    handover: float = 0.0
    # False: the rollouts apply each control at once, without the actuators' slew rates.
    rollout_rate_limits: bool = True
    switch_margin: float = 0.05  # relative cost advantage needed to leave last step's choice
    # ... and to leave its path (its spiral, at any speed rule; module docstring, step 3)
    path_margin: float = 0.1
    # Near the dead end, before its centre is across, the ego takes the best feasible lane
    # change that moves it towards the target lane over any candidate that is no lane change,
    # and commitment never holds it farther from the target lane than the best candidate; once
    # across, any feasible path in the target lane wins over backing out of it.  The paper's
    # cost barely tells a lane change from driving on at low speed (speed tracking dominates;
    # the spiral moves the ego little sideways within the horizon), so the tie went to the
    # candidate without steering and the ego merged after the baselines (docs/results.md).
    merge_first: bool = True
    # [m] ... within this of the dead end (the ego's centre along the source lane); farther back
    # the source lane may be the faster one (an on-ramp's free acceleration lane)
    merge_room: float = 30.0
    # [m] ... and while it waits there for a gap (no lane change taken, its centre not across)
    # it stands this much farther back than the stop profile's point before the terminal line:
    # the target lane flows past from behind, so every gap reaches a point farther back sooner
    # (standing at the line, it merged 0.1-1 s after the baselines when the same driver let all
    # three in; docs/results.md)
    wait_setback: float = 4.0
    soft_collision: bool = False  # paper §V: the safety constraint as a penalty
    # The speed rule of the keep-the-source-lane spiral: "stop" (v_ref, but able to stand before
    # the terminal line; ours) or "faster" (towards v_ref: the paper's speed tracking).
    source_speed: str = "stop"
    # Safety rules beyond the paper's (each False: as the paper writes it; see ``EXTENSIONS``).
    box_gap: bool = True  # g with the corner deficit and the edge normals (else circles only)
    brake_reference: bool = True  # never stricter than maximum braking, step by step
    margin_recovery: bool = True  # inside the margin now: may stay, not get closer
    hard_gap: bool = True  # within HARD_GAP of anything: not any closer
    road_edge: bool = True  # every planned box on the road
    standing_buffer: bool = True  # no front/rear buffer ahead of a vehicle predicted to stand
    predicted_heading: bool = True  # predicted vehicles turn towards their predicted motion
    terminal_cap: bool = True  # the terminal half-plane capped at the lane boundary
    lambda_g: float = 1e6  # weight of the soft safety penalty
    perception_radius: float = 40.0  # [m] vehicles considered
    max_agents: int = 12

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool | tuple):
                continue
            if isinstance(value, str):
                continue
            if not math.isfinite(value) and not (f.name == "ade_cap" and value == math.inf):
                raise ValueError(f"NNMPCParams.{f.name} must be finite, got {value!r}")
            if f.name.startswith("lambda") and value < 0:
                raise ValueError(f"NNMPCParams.{f.name} must be >= 0, got {value!r}")
        for name in (
            "dt",
            "horizon",
            "v_ref",
            "accel",
            "decel",
            "perception_radius",
            "source_lookahead",
        ):
            if not getattr(self, name) > 0:
                raise ValueError(f"NNMPCParams.{name} must be > 0, got {getattr(self, name)!r}")
        steps = self.horizon / self.dt
        if abs(steps - round(steps)) > 1e-6 or round(steps) < 1:
            raise ValueError(
                f"NNMPCParams.horizon ({self.horizon} s) must be a multiple of dt ({self.dt} s)"
            )
        if not 0 < self.discount <= 1:
            raise ValueError(f"NNMPCParams.discount must be in (0, 1], got {self.discount!r}")
        if min(self.eps_lng, self.eps_lat, self.ade_cap, self.terminal_setback, self.handover) < 0:
            raise ValueError(
                "NNMPCParams eps_lng, eps_lat, ade_cap, terminal_setback, handover must be >= 0"
            )
        for name in ("switch_margin", "path_margin"):
            if getattr(self, name) < 0:
                raise ValueError(f"NNMPCParams.{name} must be >= 0, got {getattr(self, name)!r}")
        if not self.lane_change_lookaheads or min(self.lane_change_lookaheads) <= 0:
            raise ValueError(
                "NNMPCParams.lane_change_lookaheads must be positive, "
                f"got {self.lane_change_lookaheads!r}"
            )
        unknown = set(self.lane_change_speeds) - set(SPEED_RULES)
        if unknown:
            raise ValueError(
                f"NNMPCParams.lane_change_speeds: unknown {sorted(unknown)}; use {SPEED_RULES}"
            )
        if any(not 0 <= o < 3.0 for o in self.nudge_offsets):
            raise ValueError(
                f"NNMPCParams.nudge_offsets must be in [0, 3) m, got {self.nudge_offsets!r}"
            )
        if self.source_speed not in (*SPEED_RULES, "stop"):
            raise ValueError(
                f"NNMPCParams.source_speed must be one of {(*SPEED_RULES, 'stop')}, "
                f"got {self.source_speed!r}"
            )
        if not isinstance(self.max_agents, int) or isinstance(self.max_agents, bool):
            raise ValueError(f"NNMPCParams.max_agents must be an int, got {self.max_agents!r}")
        if self.ade_window < 1 or self.max_agents < 1:
            raise ValueError("NNMPCParams.ade_window and max_agents must be >= 1")

    @property
    def steps(self) -> int:
        return int(round(self.horizon / self.dt))
