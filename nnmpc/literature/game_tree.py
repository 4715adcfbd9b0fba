"""The game-tree baseline (after Isele 2019, "Interactive decision making for autonomous
vehicles in dense traffic", arXiv 1909.12914; the NNMPC paper §IV-D-2: "estimates driving
intentions of other drivers using a game tree", one vehicle at a time).

The ego and the interacting driver ``j`` (:mod:`nnmpc.literature.scene`) take turns over
``depth`` plies of ``ply`` seconds.  In a ply the ego picks one of len(accels) x 3 actions (an
acceleration held for the ply, and a lateral goal: *keep* the lane centre, *signal* at the
boundary, *merge* into the target lane; merge is forced once the ego's centre is across), then
``j`` *yields* or *proceeds* (scene's driver model).  ``j`` is of one of two types: a
*cooperative* driver yields whenever the ego asks (signals or merges ahead of it), an
*aggressive* one never does.  Its move is a chance node the first time the ego asks in a
branch, P(yield) = b with ``b`` the belief that ``j`` is cooperative; from then on its type is
known in that branch and its moves follow from it.  Leaves are valued by expectimax on the
scene's cost c (progress, merge, gaps, comfort, collisions):

    V(node) = min_e sum_y P(y | node, e) [c(node, e, y) + gamma V(child)],

and the root's best action is driven for one planning step (receding horizon).  The belief is
learnt from what ``j`` does while the ego signals: its mean acceleration over the last
``accel_window`` x 0.3 s is a cooperative (yielding) driver's ~ N(``mu_yield``, ``sigma``) or
an aggressive one's ~ N(``mu_not``, ``sigma``) (a driver standing behind the signalling ego
counts as yielding); Bayes' rule, each update first mixing
``forget`` of the prior back in so that a driver's mind can change.  Where the
source is silent (action sets, depth, ply, driver model, costs) the values are our choices;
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
    World,
    WorldParams,
    ego_waypoints,
    observed_accel,
    scene_of,
    signalling,
    step_world,
    world_of,
)
from nnmpc.vehicle import BicycleParams

LATERAL = ("keep", "signal", "merge")


@dataclass(frozen=True)
class GameTreeParams:
    ply: float = 1.0  # [s]
    depth: int = 3  # plies
    substeps: int = 4  # per ply, for the motion and the collision check
    accels: tuple[float, ...] = (-2.0, 0.0, 1.0)  # [m/s^2] the ego's longitudinal actions
    prior: float = 0.5  # P(cooperative) of a driver never observed
    mu_yield: float = -0.8  # [m/s^2] a yielding driver's acceleration
    mu_not: float = 0.1  # [m/s^2] a proceeding one's
    sigma: float = 0.6  # [m/s^2]
    forget: float = 0.05  # per update, the share of the prior mixed back in
    accel_window: int = 3  # steps of 0.3 s
    gamma: float = 0.95  # per ply
    world: WorldParams = field(default_factory=WorldParams)

    def __post_init__(self) -> None:
        for name in ("prior", "forget", "gamma"):
            value = getattr(self, name)
            if not 0 <= value <= 1:
                raise ValueError(f"GameTreeParams.{name} must be in [0, 1], got {value!r}")
        for name in ("ply", "sigma"):
            if not getattr(self, name) > 0:
                raise ValueError(f"GameTreeParams.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("depth", "substeps", "accel_window"):
            if not 1 <= getattr(self, name) <= (4 if name == "depth" else 50):
                raise ValueError(f"GameTreeParams.{name} out of range: {getattr(self, name)!r}")
        if not self.accels or not all(math.isfinite(a) for a in self.accels):
            raise ValueError(f"GameTreeParams.accels must be finite numbers, got {self.accels!r}")


class GameTreePlanner(Planner):
    """Expectimax over the ego's and the interacting driver's moves (module docstring)."""

    name = "game-tree"

    def __init__(
        self,
        params: GameTreeParams | None = None,
        vehicle: BicycleParams | None = None,
        v_ref: float = 5.0,
    ) -> None:
        super().__init__()
        self.params = params or GameTreeParams()
        self.model = Model.of(self.params.world, vehicle, v_ref)
        self.belief: dict[str, float] = {}
        self._last_update = -math.inf

    def reset(self) -> None:
        super().reset()
        self.belief = {}
        self._last_update = -math.inf

    def observe(self, inp: PlannerInput, scene: Scene) -> None:
        """Bayes' rule on the interacting driver's acceleration while the ego signals."""
        g = self.params
        if scene.j is None or inp.t - self._last_update < OBS_DT - 1e-9:
            return
        if not signalling(np.array([scene.d]), scene)[0]:
            return
        self._last_update = inp.t
        agent = next(a for a in inp.agents if a.agent_id == scene.j.agent_id)
        acc = observed_accel(agent, inp.history_dt, OBS_DT, g.accel_window)
        if agent.v < STANDING:  # it has stopped for the signalling ego: a yield
            acc = g.mu_yield
        n_y = math.exp(-0.5 * ((acc - g.mu_yield) / g.sigma) ** 2)
        n_n = math.exp(-0.5 * ((acc - g.mu_not) / g.sigma) ** 2)
        b = (1 - g.forget) * self.belief.get(agent.agent_id, g.prior) + g.forget * g.prior
        self.belief[agent.agent_id] = b * n_y / max(b * n_y + (1 - b) * n_n, 1e-300)

    def search(self, scene: Scene, b0: float) -> tuple[int, np.ndarray]:
        """The root's best action (index into accels x LATERAL) and every action's value."""
        g = self.params
        goals = np.array([0.0, scene.d_signal, scene.d_t])
        act_a = np.repeat(np.asarray(g.accels, dtype=float), len(goals))
        act_d = np.tile(goals, len(g.accels))
        n_act = len(act_a)
        world: World = world_of(scene)
        known = np.array([False])  # j's type is known in the branch (it has been asked)
        coop = np.array([False])  # and that type
        costs, probs = [], []
        h = g.ply / g.substeps
        for _ in range(g.depth):
            n = len(world.se)
            parent = np.repeat(np.arange(n), 2 * n_act)
            world, known, coop = world.take(parent), known[parent], coop[parent]
            a = np.tile(np.repeat(act_a, 2), n)
            goal = np.tile(np.repeat(act_d, 2), n)
            goal = np.where(world.merged | (world.de > scene.boundary), scene.d_t, goal)
            yields = np.tile([False, True], n * n_act)
            asked = (signalling(world.de, scene) | (goal >= scene.d_signal)) & (world.sj < world.se)
            if scene.j is None:
                asked[:] = False
            cost = np.zeros(len(a))
            for _ in range(g.substeps):
                world, c = step_world(world, scene, a, goal, yields, h, self.model)
                cost += c
            chance = asked & ~known
            p_yes = np.where(chance, b0, (known & coop & asked).astype(float))
            probs.append(np.where(yields, p_yes, 1.0 - p_yes))
            coop = np.where(chance, yields, coop)
            known = known | chance
            costs.append(cost)
        value = np.zeros(len(costs[-1]))
        for cost, prob in zip(reversed(costs), reversed(probs), strict=True):
            q_e = (prob * (cost + g.gamma * value)).reshape(-1, n_act, 2).sum(axis=-1)
            value = q_e.min(axis=-1)
        return int(np.argmin(q_e[0])), q_e[0]

    def _plan(self, inp: PlannerInput) -> PlannerOutput:
        g, w = self.params, self.params.world
        scene = scene_of(inp, w)
        self.observe(inp, scene)
        b = self.belief.get(scene.j.agent_id, g.prior) if scene.j else float("nan")
        diag: dict[str, float | str] = {"interacting": scene.j.agent_id if scene.j else ""}
        diag["belief"] = b
        if scene.merged:  # in the target lane: follow it
            a_cmd, goal, intention = self.model.a_max, scene.d_t, "target-lane"
        else:
            best, values = self.search(scene, g.prior if math.isnan(b) else b)
            n_lat = len(LATERAL)
            a_cmd = g.accels[best // n_lat]
            lateral = LATERAL[best % n_lat]
            if scene.committed:
                lateral = "merge"
            goal = {"keep": 0.0, "signal": scene.d_signal, "merge": scene.d_t}[lateral]
            intention = {"keep": "source", "signal": "signal", "merge": "target"}[lateral]
            diag.update(value=float(values[best]), accel_cmd=a_cmd)
        wps = ego_waypoints(inp, scene, a_cmd, goal, self.model)
        return PlannerOutput(wps, w.waypoint_dt, intention, diagnostics=diag)
