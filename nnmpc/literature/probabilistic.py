"""The probabilistic baseline (after Wei, Dolan and Litkouhi, IV 2013, "Autonomous Vehicle
Social Behavior for Highway Entrance Ramp Management": the intention-integrated prediction-
and cost-function-based algorithm, iPCB; the NNMPC paper §IV-D-2: "classifies 'yielding'
behavior by projecting a relative acceleration onto a pre-determined Gaussian distribution of
yielding", one vehicle at a time).

The three stages of iPCB, with the ego as the merger (Wei's host is the main-line car; the
NNMPC paper reverses the roles):

1. *intention estimator*: the interacting driver ``j``'s acceleration relative to the ego's,
   a_rel = a_j - a_ego (means over the last ``accel_window`` x 0.3 s), projected onto the
   Gaussian of yielding: P(yield) = 1 - Phi((a_rel - mu) / sigma) (1 when there is no ``j``
   or it stands: a yielding driver that has stopped no longer decelerates);
2. *prediction engine*, per candidate strategy and intention: the candidates are a held
   acceleration (``accels``) x the time from now at which the lane change starts
   (``starts``; inf: stay, waiting at the signalling offset); under *yield* ``j`` follows the
   ego, under *not yield* its own leader (scene's driver model), over ``horizon`` seconds;
3. *cost-function-based evaluation*: the candidate of least expected cost

       E[J] = P(yield) J_yield + (1 - P(yield)) J_not

   (J the scene's cost: progress, merge, gaps, comfort, collisions) is driven for one planning
   step.  There is no veto: a misread driver is a collision risk the expectation accepts.

Where the source is silent (features, Gaussian, candidates, costs) the values are our choices;
docs/design.md lists them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from nnmpc.interface import Planner, PlannerInput, PlannerOutput
from nnmpc.literature.scene import (
    OBS_DT,
    STANDING,
    Model,
    Scene,
    WorldParams,
    ego_waypoints,
    observed_accel,
    scene_of,
    step_world,
    world_of,
)
from nnmpc.vehicle import BicycleParams


@dataclass(frozen=True)
class ProbabilisticParams:
    mu: float = -0.5  # [m/s^2] centre of the Gaussian of yielding (relative acceleration)
    sigma: float = 0.5  # [m/s^2]
    accel_window: int = 3  # steps of 0.3 s
    accels: tuple[float, ...] = (-2.0, -1.0, 0.0, 1.0)  # [m/s^2]
    starts: tuple[float, ...] = (0.0, 1.0, 2.0, math.inf)  # [s] lane change from now + this
    horizon: float = 5.0  # [s]
    substep: float = 0.25  # [s]
    world: WorldParams = field(default_factory=WorldParams)

    def __post_init__(self) -> None:
        for name in ("sigma", "horizon", "substep"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise ValueError(
                    f"ProbabilisticParams.{name} must be > 0, got {getattr(self, name)}"
                )
        if not 1 <= self.accel_window <= 50:
            raise ValueError(
                f"ProbabilisticParams.accel_window out of range: {self.accel_window!r}"
            )
        if not self.accels or not all(math.isfinite(a) for a in self.accels):
            raise ValueError(f"ProbabilisticParams.accels must be finite, got {self.accels!r}")
        if not self.starts or not all(s >= 0 for s in self.starts):
            raise ValueError(f"ProbabilisticParams.starts must be >= 0, got {self.starts!r}")


def p_yield(a_rel: float, mu: float, sigma: float) -> float:
    """1 - Phi((a_rel - mu) / sigma): the share of the yielding Gaussian above ``a_rel``."""
    return 0.5 * math.erfc((a_rel - mu) / (sigma * math.sqrt(2.0)))


class ProbabilisticPlanner(Planner):
    """Least expected cost over strategies, weighted by the yielding classifier (docstring)."""

    name = "probabilistic"

    def __init__(
        self,
        params: ProbabilisticParams | None = None,
        vehicle: BicycleParams | None = None,
        v_ref: float = 5.0,
    ) -> None:
        super().__init__()
        self.params = params or ProbabilisticParams()
        self.model = Model.of(self.params.world, vehicle, v_ref)

    def yield_probability(self, inp: PlannerInput, scene: Scene) -> float:
        """P(yield) of the interacting driver (stage 1; 1 without one)."""
        pr = self.params
        if scene.j is None:
            return 1.0
        agent = next(a for a in inp.agents if a.agent_id == scene.j.agent_id)
        if agent.v < STANDING:  # stopped behind the signalling ego: it waits for it
            return 1.0
        a_j = observed_accel(agent, inp.history_dt, OBS_DT, pr.accel_window)
        a_e = observed_accel(inp.ego, inp.history_dt, OBS_DT, pr.accel_window)
        return p_yield(a_j - a_e, pr.mu, pr.sigma)

    def expected_costs(self, scene: Scene, p: float) -> np.ndarray:
        """E[J] (len(accels) x len(starts),) of every candidate (stages 2 and 3)."""
        pr = self.params
        a = np.repeat(np.asarray(pr.accels, dtype=float), len(pr.starts))
        start = np.tile(np.asarray(pr.starts, dtype=float), len(pr.accels))
        n = len(a)
        world = world_of(scene).take(np.zeros(2 * n, dtype=int))  # [not yield; yield] x candidates
        a2, start2 = np.tile(a, 2), np.tile(start, 2)
        yields = np.repeat([False, True], n)
        cost = np.zeros(2 * n)
        for i in range(int(round(pr.horizon / pr.substep))):
            t = i * pr.substep
            goal = np.where((t >= start2) | (world.de > scene.boundary), scene.d_t, scene.d_signal)
            world, c = step_world(world, scene, a2, goal, yields, pr.substep, self.model)
            cost += c
        return (1.0 - p) * cost[:n] + p * cost[n:]

    def _plan(self, inp: PlannerInput) -> PlannerOutput:
        pr, w = self.params, self.params.world
        scene = scene_of(inp, w)
        diag: dict[str, float | str] = {"interacting": scene.j.agent_id if scene.j else ""}
        if scene.merged:  # in the target lane: follow it
            a_cmd, goal, intention = self.model.a_max, scene.d_t, "target-lane"
        else:
            p = self.yield_probability(inp, scene)
            costs = self.expected_costs(scene, p)
            best = int(np.argmin(costs))
            a_cmd = pr.accels[best // len(pr.starts)]
            merge = pr.starts[best % len(pr.starts)] <= 0.0 or scene.committed
            goal = scene.d_t if merge else scene.d_signal
            intention = "target" if merge else "signal"
            diag.update(p_yield=p, expected_cost=float(costs[best]), accel_cmd=a_cmd)
        wps = ego_waypoints(inp, scene, a_cmd, goal, self.model)
        return PlannerOutput(wps, w.waypoint_dt, intention, diagnostics=diag)
