"""The reinforcement-learning baseline: a PPO policy (stable-baselines3) as a planner.

``--planner ppo`` loads ``planner.model``'s policy when it names a ``.zip`` file, else the
shipped one (``POLICY``, trained by ``make ppo-policy``: ``training ppo``).  The policy was
trained in ``cosim/LaneChange-v0`` with ``ENV_KWARGS`` (discrete meta-actions, normalised
observations, 0.2 s decisions): every ``DECISION_PERIOD`` it reads the same observation from the
planner's input (the ego's filtered estimate and the tracked vehicles) and picks a
meta-action, which :class:`cosim.meta_actions.MetaActionPlanner` turns into a lane-keeping plan
for the trackers every tick.  stable-baselines3 is an optional extra (``pip install -e
'.[rl]'``); without it the planner's construction says so.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cosim.config import RunConfig, vehicle_params
from cosim.meta_actions import MetaActionPlanner
from cosim.observation import Observer
from nnmpc.interface import PlannerInput, PlannerOutput, RoadContext

POLICY = Path(__file__).resolve().parent / "models" / "ppo_lanechange.zip"
DECISION_PERIOD = 0.2  # [s]
N_VEHICLES = 6
# How the policy's environment is made (training ppo and this planner agree on it).
ENV_KWARGS = {"action_type": "discrete", "normalize": True, "decision_period": DECISION_PERIOD,
              "n_vehicles": N_VEHICLES}  # fmt: skip


def load_policy(path: Path):
    """The PPO policy saved at ``path`` (a stable-baselines3 ``.zip``), on the CPU."""
    try:
        from stable_baselines3 import PPO
    except ImportError:
        raise KeyError("planner ppo needs stable-baselines3: pip install -e '.[rl]'") from None
    if not Path(path).is_file():
        raise KeyError(f"no PPO policy at {str(path)!r} (make ppo-policy trains one)")
    return PPO.load(str(path), device="cpu")


class PPOPlanner(MetaActionPlanner):
    """A trained policy's meta-action every ``DECISION_PERIOD``, executed as lane keeping."""

    name = "ppo"

    def __init__(self, policy, observer: Observer, v_ref: float) -> None:
        super().__init__(v_ref)
        self.policy = policy
        self.observer = observer
        self._next_decision = -np.inf

    def reset(self) -> None:
        super().reset()
        self._next_decision = -np.inf

    def initialize(self, road: RoadContext) -> None:
        self.observer.start(road)

    def _plan(self, inp: PlannerInput) -> PlannerOutput:
        if inp.t + 1e-9 >= self._next_decision:
            e = inp.ego
            poses = np.array([[a.x, a.y, a.psi, a.v] for a in inp.agents]).reshape(-1, 4)
            obs = self.observer.features(
                inp.road, np.array([e.x, e.y, e.psi, e.v]),
                np.zeros(2) if inp.ego_command is None else inp.ego_command,
                poses, [a.length for a in inp.agents],
            )  # fmt: skip
            action, _ = self.policy.predict(obs, deterministic=True)
            self.select(int(action))
            self._next_decision = inp.t + DECISION_PERIOD
        return super()._plan(inp)


def ppo_planner(config: RunConfig) -> PPOPlanner:
    """``--planner ppo``: the policy of ``planner.model`` if it is a ``.zip``, else ``POLICY``."""
    model = config.planner.model
    path = Path(model) if model.endswith(".zip") else POLICY
    vehicle = vehicle_params(config)
    observer = Observer(N_VEHICLES, vehicle, config.sensors.range, normalize=True)
    return PPOPlanner(load_policy(path), observer, config.planner.v_ref)
