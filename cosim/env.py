"""Gymnasium environment ``cosim/LaneChange-v0``: the co-simulation with the ego driven by an agent.

``import cosim.env`` registers it; ``gymnasium.make("cosim/LaneChange-v0", scenario="agg-dense")``
makes it.  The world is ``cosim run``'s: the same scenarios (presets or a ``ScenarioSpec``), SUMO's
traffic through libsumo, the cooperativeness layer, the noisy sensors and their filters, the
kinematic bicycle with its actuators, collisions from true geometry.  Only the planner and its
trackers are replaced by the agent's action.

One step is one SUMO step (``sim.step_length``, 0.05 s by default):

- **action** (2,) float32 ``Box``: the commanded acceleration a [m/s^2] in [a_emergency, a_max]
  and road-wheel steering angle delta [rad] in [-delta_max, delta_max] (``BicycleParams``:
  [-9, 3] and [-0.5, 0.5]).  The actuators follow it at their slew rates (jerk 2 m/s^3, or
  15 m/s^3 when a < a_min = -5, the emergency brake; steering 0.8 rad/s), as for every planner.
- **observation** (8 + 6 K,) float32 ``Box`` (K = ``n_vehicles``, 6 by default), from what the
  ego's sensors and filters estimate, in the road frame (s along the source lane, 0 at the dead
  end; d across it, positive towards the target lane): the ego block ``EGO_FEATURES`` =
  (s [m], d [m], heading relative to the lane [rad], speed [m/s], applied a [m/s^2], applied
  delta [rad], distance to the goal along the road [m], lateral offset of the target lane's
  centre from the ego [m]), then the K nearest tracked vehicles, nearest first, each
  ``VEHICLE_FEATURES`` = (present 0/1, ds [m], dd [m] relative to the ego, speed [m/s],
  heading relative to the lane [rad], length [m]); absent rows are zeros.  The broken car that
  closes the lane is one of the tracked vehicles once it is within the sensors' range
  (``sensors.range``, 60 m).  Bounds: |s|, distance to the goal <= 10 km,
  |d| <= 100 m, headings in [-pi, pi], speeds in [0, 100] m/s, the applied inputs in the
  action's bounds, ds and dd within the sensor range (``sensors.range``), length <= 50 m;
  values beyond them are clipped.  For an agent that wants [-1, 1] actions:
  ``gymnasium.wrappers.RescaleAction(env, -1, 1)``.
- **reward** (``RewardWeights``), per step:
  r = w_progress ds - w_jerk (j / j_max)^2 - w_steer (delta' / delta'_max)^2
      + w_goal [success] + w_collision [collision],
  with ds the ego's progress along the road [m] (of its filtered estimate, as the agent sees
  it), j the applied jerk [m/s^3] and delta' the
  steering rate [rad/s] (their comfort limits ``jerk_max`` and ``steer_rate_max``).
- **terminated**: success (the goal reached in the target lane), a collision (a vehicle or the
  road's edge) or an error (the ego left SUMO); **truncated**: the time limit
  (``sim.time_limit``).  ``info`` holds ``t``, ``outcome`` (None while running),
  ``collided_with``, ``yielding_drivers`` and, with an ``expert``, ``expert_action``.
- ``render_mode="rgb_array"``: ``render()`` gives the scene as ``cosim animate`` draws it.
- ``reset(seed=n)``, n in [0, 2^31), runs the traffic of ``cosim run --seed n`` (reproducible:
  the same seed gives the same episode for the same actions); without a seed, one is drawn
  from the environment's generator.
- ``expert="nnmpc"`` (or any planner name of ``cosim run``): that planner plans every
  ``replan_period`` as in ``cosim run`` and ``info["expert_action"]`` is its trackers' command
  for the next step: a policy to imitate or to compare against.  Stepping with exactly that
  action is the expert's own step (its emergency flag included: the planner's "brake"
  intention, not the rule above), so the episode is the one ``cosim run`` drives, to the bit.

libsumo runs one simulation per process: one environment per process (a second one's ``reset``
raises ``RuntimeError``); vectorise with ``gymnasium.vector.AsyncVectorEnv`` (a process each).
An episode's end closes its SUMO simulation; ``env.unwrapped.simulation`` then holds its logs
(``recorder.trajectories()``, ``recorder.ego_log()``, ``summary(wall_s)``) until the next
``reset``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from cosim.api import resolve_config
from cosim.config import RunConfig, vehicle_params
from cosim.planners import make_planner
from cosim.runner import prepare
from cosim.simulation import Simulation
from nnmpc.geometry import wrap_angle
from nnmpc.interface import Planner, PlannerInput, PlannerOutput
from sumo_scenarios import EGO_ID, ScenarioSpec, build

ENV_ID = "cosim/LaneChange-v0"
EGO_FEATURES = ("s", "d", "heading", "speed", "accel", "steer", "to_goal", "to_target")
VEHICLE_FEATURES = ("present", "ds", "dd", "speed", "heading", "length")
SEED_BOUND = 2**31 - 1  # scenario seeds drawn when reset() gets none
# Bounds of the observation (values beyond them are clipped): road-frame distances [m], speed
# [m/s], vehicle length [m].
FAR, WIDE, FAST, LONG = 1e4, 100.0, 100.0, 50.0


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward's terms (module docstring)."""

    progress: float = 0.1  # per metre along the road
    goal: float = 10.0  # once, on success
    collision: float = -10.0  # once, on a collision
    jerk: float = 0.01  # times (jerk / jerk_max)^2, per step
    steer: float = 0.01  # times (steering rate / steer_rate_max)^2, per step


class ExternalControl(Planner):
    """The placeholder planner of an agent-driven ego: it never plans (the action drives)."""

    name = "external"
    replan_period = math.inf

    def _plan(self, inp: PlannerInput) -> PlannerOutput:
        return PlannerOutput(np.array([[inp.ego.x, inp.ego.y, inp.ego.v]]), 0.1, "external")


class LaneChangeEnv(gym.Env):
    """The lane change before a closed lane, one SUMO step per ``step`` (module docstring).

    ``scenario``: a preset name (``cosim run --scenario``) or a ``ScenarioSpec``;
    ``overrides``: ``{"section.field": value}`` as ``cosim run --set``; ``config``: a
    ``RunConfig`` or a TOML file; ``expert``: a planner name or None; ``n_vehicles``: K, the
    tracked vehicles in the observation; ``render_mode`` "rgb_array": ``render()`` returns the
    scene around the ego (as ``cosim animate`` draws it) as an (H, W, 3) uint8 array.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(
        self,
        scenario: str | ScenarioSpec = "agg-dense",
        *,
        overrides: Mapping[str, Any] | Sequence[str] | None = None,
        config: RunConfig | str | None = None,
        expert: str | None = None,
        n_vehicles: int = 6,
        reward: RewardWeights | None = None,
        render_mode: str | None = None,
    ) -> None:
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self._scene = None
        if not (isinstance(n_vehicles, int) and n_vehicles >= 0):
            raise ValueError(f"n_vehicles must be an integer >= 0, got {n_vehicles!r}")
        self._args = (scenario, overrides, config)
        self.expert = expert
        # validated now, not at the first reset: a bad name fails where it is written
        cfg = resolve_config(scenario, expert or "nnmpc", 0, overrides, config)
        if expert is not None and not make_planner(cfg).drives_ego:
            raise ValueError(
                f"expert {expert!r} hands the ego to SUMO; choose a planner that drives it"
            )
        self.n_vehicles = n_vehicles
        self.weights = reward or RewardWeights()
        self.vehicle = v = vehicle_params(cfg)  # what ``Simulation`` drives
        self.action_space = spaces.Box(
            np.array([v.a_emergency, -v.delta_max], dtype=np.float32),
            np.array([v.a_max, v.delta_max], dtype=np.float32),
            dtype=np.float32,
        )
        reach = cfg.sensors.range  # [m] no tracked vehicle is farther than this
        ego_lo = (-FAR, -WIDE, -math.pi, 0.0, v.a_emergency, -v.delta_max, -FAR, -WIDE)
        ego_hi = (FAR, WIDE, math.pi, FAST, v.a_max, v.delta_max, FAR, WIDE)
        veh_lo, veh_hi = (
            (0.0, -reach, -reach, 0.0, -math.pi, 0.0),
            (1.0, reach, reach, FAST, math.pi, LONG),
        )
        self._low = np.array(ego_lo + veh_lo * n_vehicles, dtype=np.float32)
        self._high = np.array(ego_hi + veh_hi * n_vehicles, dtype=np.float32)
        self.observation_space = spaces.Box(self._low, self._high, dtype=np.float32)
        self.simulation: Simulation | None = None
        self._running = False
        self._expert: tuple[np.ndarray, np.ndarray] | None = None  # (action, its command)

    # -- gymnasium API -----------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict | None = None
    ) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self._stop()
        self._drop_scene()  # the next episode's road may differ
        run_seed = int(seed) if seed is not None else int(self.np_random.integers(SEED_BOUND))
        scenario, overrides, config = self._args
        cfg = resolve_config(scenario, self.expert or "nnmpc", run_seed, overrides, config)
        if self.expert is None:
            sim = Simulation(cfg, ExternalControl(), files=build(cfg.scenario))
        else:
            sim = prepare(cfg)
        self.simulation = sim
        sim.start()  # the first state observed (and, with an expert, planned for)
        self._running = True
        ctx = sim.context
        # constant over the episode: the goal's s and the target lane's d in the road frame
        self._goal_s = float(ctx.road_frame(ctx.goal[None])[0][0])
        self._target_d = ctx.target_offset()
        obs = self._observation()
        self._s = self._ego_s
        self._advise()
        return obs, self._info()

    def _checked(self, action: object) -> np.ndarray:
        """``action`` as a float32 array of the action space's shape, or ``ValueError``: a
        NaN would otherwise turn the ego's state into NaN for the rest of the episode."""
        shape = self.action_space.shape
        try:
            arr = np.asarray(action, dtype=np.float32)
        except (TypeError, ValueError):
            raise ValueError(
                f"action must be numbers of shape {shape}, got {type(action).__name__}"
            ) from None
        if arr.shape != shape:
            raise ValueError(f"action must have shape {shape}, got {arr.shape}")
        if not np.isfinite(arr).all():
            raise ValueError(f"action must be finite, got {arr.tolist()}")
        return arr

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        sim = self.simulation
        if not self._running or sim is None:
            raise RuntimeError("call reset() before step(), and again after an episode ends")
        u_prev = sim.u.copy()
        action = self._checked(action)
        if self._expert is not None and np.array_equal(action, self._expert[0]):
            sim.step()  # the expert's own step: its command unrounded, its emergency flag
        else:
            sim.step(action.astype(float))
        outcome = sim.outcome
        done = outcome is not None
        seen = EGO_ID in sim.state.ids  # not when the ego has left SUMO (an error)
        obs = self._observation() if seen else self._last_obs
        s = self._ego_s if seen else self._s
        w, v = self.weights, self.vehicle
        jerk = (sim.u[0] - u_prev[0]) / sim.dt
        steer_rate = (sim.u[1] - u_prev[1]) / sim.dt
        reward = (
            w.progress * (s - self._s)
            - w.jerk * (jerk / v.jerk_max) ** 2
            - w.steer * (steer_rate / v.steer_rate_max) ** 2
            + (w.goal if outcome == "success" else 0.0)
            + (w.collision if outcome == "collision" else 0.0)
        )
        self._s = s
        if done:  # libsumo is freed for the next episode (or a cosim.run); the logs stay
            self._stop()
        self._advise()
        terminated = outcome in ("success", "collision", "error")
        return obs, float(reward), terminated, outcome == "timeout", self._info()

    def render(self) -> np.ndarray | None:
        """The scene now as an RGB array (H, W, 3) with ``render_mode="rgb_array"``, else None:
        the lanes, every vehicle as its box (drivers yielding to the ego gold), the expert's
        plan, the time."""
        sim = self.simulation
        if self.render_mode != "rgb_array" or sim is None or not hasattr(sim, "context"):
            return None
        from cosim.views.animate import Scene  # matplotlib only when asked for

        if self._scene is None:
            cfg = sim.config.scenario
            self._scene = Scene(sim.context, f"{cfg.name} / seed {cfg.seed}")
        st = sim.state
        poses = np.column_stack([st.xy, st.psi, st.length, st.width])
        if EGO_ID in st.ids:  # the true pose of the ego, as the collision check sees it
            poses[st.index(EGO_ID), :3] = sim.ego.z_true[:3]
        out = sim.plan_out if self.expert is not None else None
        plan = out.waypoints[:, :2] if out is not None and len(out.waypoints) else None
        label = f"t = {sim.t:5.1f} s" + (f", {out.intention}" if out is not None else "")
        self._scene.draw(list(st.ids), poses, set(sim.coop.yielding()), plan, label)
        return self._scene.image()

    def close(self) -> None:
        self._stop()
        self._drop_scene()
        super().close()

    def _drop_scene(self) -> None:
        if self._scene is not None:
            import matplotlib.pyplot as plt

            plt.close(self._scene.fig)
            self._scene = None

    # -- helpers -----------------------------------------------------------------------------

    def _stop(self) -> None:
        if self.simulation is not None:
            self.simulation.close()
        self._running = False

    def _road_frame(self, xy: np.ndarray, psi: np.ndarray) -> np.ndarray:
        """(n, 3): s [m] (0 at the dead end), d [m] (+ towards the target lane), heading
        relative to the source lane's direction there [rad], of points ``xy`` (n, 2)."""
        ctx = self.simulation.context
        s, d = ctx.road_frame(xy)
        s_abs, _ = ctx.source_line.project(xy)
        rel = wrap_angle(psi - ctx.source_line.heading_at(s_abs))
        return np.column_stack([s, d, ctx.side * rel])  # headings as seen with d to the target

    def _observation(self) -> np.ndarray:
        """The observation now (module docstring); keeps the ego's unclipped ``s`` for the
        reward's progress term."""
        sim = self.simulation
        x, y, psi, v = sim.perception.ego_estimate
        s, d, rel = self._road_frame(np.array([[x, y]]), np.array([psi]))[0]
        self._ego_s = float(s)
        ego = [s, d, rel, max(v, 0.0), sim.u[0], sim.u[1], self._goal_s - s, self._target_d - d]
        rows = np.zeros((self.n_vehicles, len(VEHICLE_FEATURES)))
        ids, poses = sim.perception.current_tracks(sim.t) if self.n_vehicles else ([], None)
        if ids:
            xy = poses[:, :2]
            near = np.argsort(np.hypot(xy[:, 0] - x, xy[:, 1] - y), kind="stable")
            near = near[: self.n_vehicles]
            frame = self._road_frame(xy[near], poses[near, 2])
            for r, (k, (sa, da, ra)) in enumerate(zip(near, frame, strict=True)):
                rows[r] = (
                    1.0,
                    sa - s,
                    da - d,
                    poses[k, 3],
                    ra,
                    sim.perception.tracks[ids[k]].length,
                )
        obs = np.clip(np.concatenate([ego, rows.ravel()]), self._low, self._high)
        obs = obs.astype(np.float32)
        self._last_obs = obs
        return obs

    def _info(self) -> dict:
        sim = self.simulation
        info = {
            "t": sim.t,
            "outcome": sim.outcome,
            "collided_with": list(sim.referee.collided_with),
            "yielding_drivers": len(sim.coop.yielding()),
        }
        if self._expert is not None:
            info["expert_action"] = self._expert[0].copy()
        return info

    def _advise(self) -> None:
        """The expert's command for the next step, once per tick (the trackers keep state)."""
        self._expert = None
        sim = self.simulation
        if self.expert is not None and sim.outcome is None:
            cmd, _ = sim.planned_command()
            self._expert = (cmd.astype(np.float32), cmd)


gym.register(id=ENV_ID, entry_point="cosim.env:LaneChangeEnv")
