"""The learning agent's reward (``cosim.env``): its terms per tick, summed over a decision.

Per simulation tick, with ds the ego's progress along the road [m] (of what the agent observes),
j the applied jerk [m/s^3] and delta' the steering rate [rad/s]:

    progress  =  w_progress ds
    jerk      = -w_jerk (j / j_lim)^2        (0 while the car stands at either end of the tick)
    steer     = -w_steer (delta' / delta'_max)^2
    goal      =  w_goal        once, on success
    collision =  w_collision   once, on a collision (a vehicle or the road's edge)

and per decision, for shaping (0 by default): ``lane`` = w_lane times the metres the ego came
closer to the target lane's centre (negative when it moved away), ``time`` = -w_time times the
seconds that passed.

j_lim is the limit the actuators worked to in that tick: ``jerk_max`` (2 m/s^3), or
``jerk_emergency`` (15 m/s^3) while the emergency brake builds up, so each comfort term lies in
[-w, 0] per tick.  Coming to rest is the vehicle model's transition, not the agent's: the brake
holds a standing car, so the applied deceleration drops to 0 at once (from -9 m/s^2, a
"jerk" of 180 m/s^3 that cost 81 in one tick before this rule).  With the default weights a
0.2 s decision at 5 m/s earns 0.1 for progress, a full decision of the comfort limits costs
0.04 each, the goal 10 and a collision -10.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nnmpc.vehicle import BicycleParams

TERMS = ("progress", "jerk", "steer", "goal", "collision", "lane", "time")


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward's terms (module docstring)."""

    progress: float = 0.1  # per metre along the road
    goal: float = 10.0  # once, on success
    collision: float = -10.0  # once, on a collision
    jerk: float = 0.01  # times (jerk / its limit)^2, per tick
    steer: float = 0.01  # times (steering rate / steer_rate_max)^2, per tick
    lane: float = 0.0  # per metre closer to the target lane's centre
    time: float = 0.0  # per second that passes


def tick_reward(
    w: RewardWeights,
    vehicle: BicycleParams,
    dt: float,
    u_prev: np.ndarray,
    u: np.ndarray,
    standing: bool,
    outcome: str | None,
) -> dict[str, float]:
    """One tick's comfort and outcome terms: inputs applied ``u_prev`` -> ``u`` (a [m/s^2],
    delta [rad]) over ``dt`` [s]; ``standing``: the car stood at the tick's start or end.  The
    decision's progress, lane and time terms are the environment's (one observation each)."""
    jerk = 0.0
    if not standing:
        j = (u[0] - u_prev[0]) / dt
        limit = vehicle.jerk_max if abs(j) <= vehicle.jerk_max + 1e-9 else vehicle.jerk_emergency
        jerk = -w.jerk * min(1.0, float(j / limit) ** 2)
    rate = (u[1] - u_prev[1]) / dt
    return {
        "jerk": jerk,
        "steer": -w.steer * min(1.0, float(rate / vehicle.steer_rate_max) ** 2),
        "goal": w.goal if outcome == "success" else 0.0,
        "collision": w.collision if outcome == "collision" else 0.0,
    }
