"""Gymnasium environment ``cosim/LaneChange-v0``: the co-simulation with the ego driven by an agent.

``import cosim.env`` registers it; ``gymnasium.make("cosim/LaneChange-v0", scenario="agg-dense")``
makes it.  The world is ``cosim run``'s: the same scenarios (presets or a ``ScenarioSpec``), SUMO's
traffic through libsumo, the cooperativeness layer, the noisy sensors and their filters, the
kinematic bicycle with its actuators, collisions from true geometry.  Only the planner and its
trackers are replaced by the agent's action.  ``overrides={"sensors.truth": True}`` skips the
sensors and filters (true states; the fast world for learning, ``cosim bench``'s
``env_ticks_per_s``).

One ``step`` is one decision: ``decision_period`` [s] (0.2 by default, 4 SUMO steps of
``sim.step_length``; the action is held over it; an episode's end stops it early):

- **action**, ``action_type="continuous"`` (default): (2,) float32 ``Box``, the commanded
  acceleration a [m/s^2] in [a_emergency, a_max] and road-wheel steering angle delta [rad] in
  [-delta_max, delta_max] (``vehicle.*``: [-9, 3] and [-0.5, 0.5]).  The actuators follow it at
  their slew rates (jerk 2 m/s^3, or 15 m/s^3 when a < a_min = -5, the emergency brake;
  steering 0.8 rad/s), as for every planner.  For an agent that wants [-1, 1] actions:
  ``gymnasium.wrappers.RescaleAction(env, -1, 1)``.  ``action_type="discrete"``:
  ``Discrete(6)``, the meta-actions of ``cosim.meta_actions`` (idle, target_lane, source_lane,
  faster, slower, nudge) executed by our trackers.
- **observation**: ``cosim.observation`` (8 + 6 K features, K = ``n_vehicles``, 6 by default;
  ``normalize=True``: each in [-1, 1]).
- **reward**: ``cosim.reward``, its terms summed over the decision's ticks; each term's sum is in
  ``info["rewards"]``.
- **terminated**: success (the goal reached in the target lane), a collision (a vehicle or the
  road's edge) or an error (the ego left SUMO); **truncated**: the time limit
  (``sim.time_limit``).  ``info`` holds ``t``, ``outcome`` (None while running),
  ``collided_with``, ``yielding_drivers``, ``rewards`` and, with an ``expert``,
  ``expert_action``.
- ``render_mode="rgb_array"``: ``render()`` gives the scene as ``cosim animate`` draws it.
- ``reset(seed=n)``, n in [0, 2^31), runs the traffic of ``cosim run --seed n`` (reproducible:
  the same seed gives the same episode for the same actions); without a seed, one is drawn
  from the environment's generator.
- ``expert="nnmpc"`` (or any planner name of ``cosim run``; continuous actions): that planner
  plans every ``replan_period`` as in ``cosim run`` and ``info["expert_action"]`` is its
  trackers' command for the next tick: a policy to imitate or to compare against.  Stepping
  with exactly that action is the expert's own decision (its trackers' own command at every
  tick of it, its emergency flag included), so the episode is the one ``cosim run`` drives, to
  the bit.

libsumo runs one simulation per process: one environment per process (a second one's ``reset``
raises ``RuntimeError``); vectorise with ``gymnasium.vector.AsyncVectorEnv`` (a process each).
An episode's end closes its SUMO simulation; ``env.unwrapped.simulation`` then holds its logs
(``recorder.trajectories()``, ``recorder.ego_log()``, ``summary(wall_s)``) until the next
``reset``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from cosim.api import resolve_config
from cosim.bridge import close_active
from cosim.config import RunConfig, vehicle_params
from cosim.meta_actions import META_ACTIONS, MetaActionPlanner
from cosim.observation import EGO_FEATURES, VEHICLE_FEATURES, Observer
from cosim.planners import make_planner
from cosim.reward import TERMS, RewardWeights, tick_reward
from cosim.simulation import Simulation
from nnmpc.interface import Planner, PlannerInput, PlannerOutput
from sumo_scenarios import EGO_ID, ScenarioSpec, build

__all__ = ["EGO_FEATURES", "ENV_ID", "VEHICLE_FEATURES", "LaneChangeEnv", "RewardWeights"]

ENV_ID = "cosim/LaneChange-v0"
SEED_BOUND = 2**31 - 1  # scenario seeds drawn when reset() gets none
ACTION_TYPES = ("continuous", "discrete")


class ExternalControl(Planner):
    """The placeholder planner of an agent-driven ego: it never plans (the action drives)."""

    name = "external"
    replan_period = math.inf

    def _plan(self, inp: PlannerInput) -> PlannerOutput:
        return PlannerOutput(np.array([[inp.ego.x, inp.ego.y, inp.ego.v]]), 0.1, "external")


class LaneChangeEnv(gym.Env):
    """The lane change before a closed lane, one decision per ``step`` (module docstring).

    ``scenario``: a preset name (``cosim run --scenario``) or a ``ScenarioSpec``, or a list of
    them, one drawn uniformly (from the environment's generator) at every reset;
    ``overrides``: ``{"section.field": value}`` as ``cosim run --set``; ``config``: a
    ``RunConfig`` or a TOML file; ``expert``: a planner name or None; ``n_vehicles``: K, the
    vehicles in the observation; ``decision_period`` [s]: a multiple of ``sim.step_length``;
    ``action_type``: continuous or discrete; ``normalize``: observations in [-1, 1];
    ``render_mode`` "rgb_array": ``render()`` returns the scene around the ego (as ``cosim
    animate`` draws it) as an (H, W, 3) uint8 array.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(
        self,
        scenario: str | ScenarioSpec | Sequence[str | ScenarioSpec] = "agg-dense",
        *,
        overrides: Mapping[str, Any] | Sequence[str] | None = None,
        config: RunConfig | str | None = None,
        expert: str | None = None,
        n_vehicles: int = 6,
        reward: RewardWeights | None = None,
        render_mode: str | None = None,
        decision_period: float = 0.2,
        action_type: str = "continuous",
        normalize: bool = False,
    ) -> None:
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if not (isinstance(n_vehicles, int) and n_vehicles >= 0):
            raise ValueError(f"n_vehicles must be an integer >= 0, got {n_vehicles!r}")
        if action_type not in ACTION_TYPES:
            raise ValueError(
                f"action_type must be one of {', '.join(ACTION_TYPES)}, got {action_type!r}"
            )
        if expert is not None and action_type != "continuous":
            raise ValueError("an expert's actions are continuous: action_type='continuous'")
        self.render_mode = render_mode
        self._scene = None
        self.scenarios = tuple(scenario) if isinstance(scenario, list | tuple) else (scenario,)
        if not self.scenarios:
            raise ValueError("scenario: give a preset, a ScenarioSpec or a list of them")
        self._args = (overrides, config)
        self.expert = expert
        # validated now, not at the first reset: a bad name fails where it is written
        for one in self.scenarios:
            cfg = resolve_config(one, expert or "nnmpc", 0, overrides, config)
        if expert is not None and not make_planner(cfg).drives_ego:
            raise ValueError(
                f"expert {expert!r} hands the ego to SUMO; choose a planner that drives it"
            )
        self.ticks = _ticks(decision_period, cfg.sim.step_length)
        self.decision_period = self.ticks * cfg.sim.step_length
        self.action_type = action_type
        self.weights = reward or RewardWeights()
        self.vehicle = v = vehicle_params(cfg)  # what ``Simulation`` drives
        if action_type == "discrete":
            self.action_space = spaces.Discrete(len(META_ACTIONS))
        else:
            self.action_space = spaces.Box(
                np.array([v.a_emergency, -v.delta_max], dtype=np.float32),
                np.array([v.a_max, v.delta_max], dtype=np.float32),
                dtype=np.float32,
            )
        self.observer = Observer(n_vehicles, v, cfg.sensors.range, normalize)
        self.observation_space = self.observer.space
        self.simulation: Simulation | None = None
        self._running = False
        self._expert: tuple[np.ndarray, np.ndarray] | None = None  # (action, its command)
        self._last_obs = np.zeros(self.observation_space.shape, dtype=np.float32)
        self._s = 0.0

    @property
    def n_vehicles(self) -> int:
        return self.observer.n_vehicles

    # -- gymnasium API -----------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict | None = None
    ) -> tuple[np.ndarray, dict]:
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int | np.integer)):
            raise ValueError(f"seed must be an integer or None, got {seed!r}")
        super().reset(seed=seed)
        self._stop()
        self._drop_scene()  # the next episode's road may differ
        run_seed = int(seed) if seed is not None else int(self.np_random.integers(SEED_BOUND))
        overrides, config = self._args
        scenario = self.scenarios[
            int(self.np_random.integers(len(self.scenarios))) if len(self.scenarios) > 1 else 0
        ]
        cfg = resolve_config(scenario, self.expert or "nnmpc", run_seed, overrides, config)
        if self.expert is not None:
            planner = make_planner(cfg)
        elif self.action_type == "discrete":
            planner = MetaActionPlanner(cfg.planner.v_ref)
        else:
            planner = ExternalControl()
        close_active()  # libsumo runs one simulation per process: the last reset's
        sim = self.simulation = Simulation(cfg, planner, files=build(cfg.scenario))
        sim.start()  # the first state observed (and, with an expert, planned for)
        self._running = True
        self.observer.start(sim.context)
        obs = self._last_obs = self.observer.observe(sim)
        self._s = self.observer.ego_s
        self._advise()
        return obs, self._info(dict.fromkeys(TERMS, 0.0))

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        sim = self.simulation
        if not self._running or sim is None:
            raise RuntimeError("call reset() before step(), and again after an episode ends")
        if not sim.bridge.running:
            raise RuntimeError(
                "another environment's reset in this process closed this one's SUMO "
                "simulation (libsumo runs one per process); call reset()"
            )
        action = self._checked(action)
        own = self._expert is not None and np.array_equal(action, self._expert[0])
        if self.action_type == "discrete":
            sim.planner.select(int(action))
        terms = dict.fromkeys(TERMS, 0.0)
        t0 = sim.t
        command = None if own or self.action_type == "discrete" else action.astype(float)
        for _ in range(self.ticks):
            u_prev, v_prev = sim.u.copy(), sim.z_true[3]
            sim.step(command)  # None: the trackers' own command (the expert's, a meta-action's)
            standing = min(v_prev, sim.z_true[3]) <= 0.0
            tick = tick_reward(self.weights, self.vehicle, sim.dt, u_prev, sim.u, standing,
                               sim.outcome)  # fmt: skip
            for name, value in tick.items():
                terms[name] += value
            if sim.outcome is not None:
                break
        terms["time"] = -self.weights.time * (sim.t - t0)
        if EGO_ID in sim.state.ids:  # not when the ego has left SUMO (an error)
            lateral = abs(self.observer.to_target)
            self._last_obs = self.observer.observe(sim)
            terms["progress"] = self.weights.progress * (self.observer.ego_s - self._s)
            terms["lane"] = self.weights.lane * (lateral - abs(self.observer.to_target))
            self._s = self.observer.ego_s
        outcome = sim.outcome
        if outcome is not None:  # libsumo is freed for the next episode (or a cosim.run)
            self._stop()
        self._advise()
        terminated = outcome in ("success", "collision", "error")
        reward = float(sum(terms.values()))
        return self._last_obs, reward, terminated, outcome == "timeout", self._info(terms)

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

    def _checked(self, action: object) -> np.ndarray:
        """``action`` as an array of the action space's shape (discrete: an index), or
        ``ValueError``: a NaN would otherwise turn the ego's state into NaN for the rest of
        the episode."""
        if self.action_type == "discrete":
            arr = np.asarray(action)
            n = len(META_ACTIONS)
            if arr.size != 1 or arr.dtype.kind not in "iu" or not 0 <= int(arr.ravel()[0]) < n:
                raise ValueError(f"action must be an integer in [0, {n}), got {action!r}")
            return arr.reshape(())
        shape = self.action_space.shape
        raw = np.asarray(action) if not isinstance(action, str | bytes) else np.asarray(None)
        if raw.dtype.kind not in "iuf":  # complex, strings, booleans, objects: not a command
            raise ValueError(f"action must be real numbers of shape {shape}, got {raw.dtype}")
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

    def _stop(self) -> None:
        if self.simulation is not None:
            self.simulation.close()
        self._running = False

    def _info(self, terms: dict[str, float]) -> dict:
        sim = self.simulation
        info = {
            "t": sim.t,
            "outcome": sim.outcome,
            "collided_with": list(sim.referee.collided_with),
            "yielding_drivers": len(sim.coop.yielding()),
            "rewards": terms,
        }
        if self._expert is not None:
            info["expert_action"] = self._expert[0].copy()
        return info

    def _advise(self) -> None:
        """The expert's command for the next tick, once per tick (the trackers keep state)."""
        self._expert = None
        sim = self.simulation
        if self.expert is not None and sim.outcome is None:
            cmd, _ = sim.planned_command()
            self._expert = (cmd.astype(np.float32), cmd)


def _ticks(decision_period: float, step: float) -> int:
    """SUMO steps per decision, or ``ValueError`` unless ``decision_period`` [s] is a positive
    multiple of the step ``step`` [s]."""
    n = decision_period / step if isinstance(decision_period, int | float) else math.nan
    if not (math.isfinite(n) and n >= 1 - 1e-9 and abs(n - round(n)) < 1e-6):
        raise ValueError(
            f"decision_period must be a positive multiple of sim.step_length ({step:g} s), "
            f"got {decision_period!r}"
        )
    return int(round(n))


gym.register(id=ENV_ID, entry_point="cosim.env:LaneChangeEnv")
