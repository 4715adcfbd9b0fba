"""The reinforcement-learning baseline: a PPO policy (stable-baselines3) as a planner.

``--planner ppo`` loads the policy file ``planner.model`` names, or with ``default`` the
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
from cosim.meta_actions import META_ACTIONS, MetaActionPlanner
from cosim.observation import Observer
from nnmpc.interface import PlannerInput, PlannerOutput, RoadContext

POLICY = Path(__file__).resolve().parent / "models" / "ppo_lanechange.zip"
DECISION_PERIOD = 0.2  # [s]
N_VEHICLES = 6
# How the policy's environment is made (training ppo and this planner agree on it).
ENV_KWARGS = {"action_type": "discrete", "normalize": True, "decision_period": DECISION_PERIOD,
              "n_vehicles": N_VEHICLES}  # fmt: skip


MAX_DATA_BYTES = 1 << 20  # a policy zip's ``data`` (JSON hyper-parameters) is far smaller
MAX_WEIGHTS_BYTES = 64 << 20


def _refuse(path: Path, why: str) -> KeyError:
    return KeyError(f"planner.model {str(path)!r} is not a usable PPO policy: {why}")


def _plain(value: object) -> bool:
    """Whether ``value`` is plain JSON without stable-baselines3's serialized (pickled) entries."""
    if isinstance(value, dict):
        return ":serialized:" not in value and all(_plain(v) for v in value.values())
    if isinstance(value, list):
        return all(_plain(v) for v in value)
    return value is None or isinstance(value, str | int | float | bool)


def load_policy(path: Path, observation_space, action_space):
    """The PPO policy saved at ``path`` (a stable-baselines3 ``.zip``) as data, on the CPU.

    Nothing in the file runs: stable-baselines3's own ``PPO.load`` decodes every serialized
    (cloudpickle) entry of the zip's ``data``, so a crafted file ran code.  Here ``data`` is read
    as JSON and none of its serialized entries is decoded; the policy network is built from
    ``observation_space`` and ``action_space`` (this planner's, which the policy must have been
    trained on: the spaces' plain shape and size in ``data`` are checked against them) and the
    plain ``policy_kwargs`` (``net_arch`` only), and its weights come from ``policy.pth``, read
    with ``torch.load(weights_only=True)``.  A file that is not such a policy raises
    ``KeyError`` naming it and why.
    """
    import io
    import json
    import warnings
    import zipfile

    try:
        import torch
        from stable_baselines3.common.policies import ActorCriticPolicy
    except ImportError:
        raise KeyError("planner ppo needs stable-baselines3: pip install -e '.[rl]'") from None
    path = Path(path)
    if not path.is_file():
        raise KeyError(f"no PPO policy at {str(path)!r} (make ppo-policy trains one)")
    try:
        with zipfile.ZipFile(path) as zf:
            sizes = {i.filename: i.file_size for i in zf.infolist()}
            for name, bound in (("data", MAX_DATA_BYTES), ("policy.pth", MAX_WEIGHTS_BYTES)):
                if name not in sizes:
                    raise _refuse(path, f"the zip has no {name!r}")
                if sizes[name] > bound:
                    raise _refuse(path, f"its {name!r} is {sizes[name]} bytes, over {bound}")
            data = json.loads(zf.read("data"))
            weights = zf.read("policy.pth")
    except (zipfile.BadZipFile, OSError, UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise _refuse(path, f"{type(exc).__name__}: {exc}") from None
    if not isinstance(data, dict):
        raise _refuse(path, "its 'data' is not a JSON object")
    kwargs = data.get("policy_kwargs") or {}
    if not isinstance(kwargs, dict) or not _plain(kwargs) or set(kwargs) - {"net_arch"}:
        raise _refuse(path, "its policy_kwargs are not a plain net_arch (only that is read)")
    obs_shape = (data.get("observation_space") or {}).get("_shape")
    n_actions = (data.get("action_space") or {}).get("n")
    if obs_shape != list(observation_space.shape) or str(n_actions) != str(action_space.n):
        raise _refuse(
            path,
            f"it was trained on observations {obs_shape} and {n_actions} actions, this planner "
            f"gives {list(observation_space.shape)} and {action_space.n}",
        )
    try:
        with warnings.catch_warnings():  # torch's note on the pickle protocol: one line only
            warnings.simplefilter("ignore")
            state = torch.load(io.BytesIO(weights), map_location="cpu", weights_only=True)
    except Exception:  # noqa: BLE001 (torch refuses a non-tensor pickle in several ways)
        raise _refuse(path, "policy.pth holds something other than tensors") from None
    try:
        policy = ActorCriticPolicy(observation_space, action_space, lambda _: 0.0, **kwargs)
        policy.load_state_dict(state)
    except (RuntimeError, TypeError, ValueError, AttributeError) as exc:
        first = (str(exc).strip().splitlines() or [""])[0]
        raise _refuse(
            path, f"policy.pth does not fit: {type(exc).__name__}: {first[:200]}"
        ) from None
    policy.set_training_mode(False)
    return policy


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
    """``--planner ppo``: the shipped ``POLICY`` (``planner.model=default``) or the policy file
    ``planner.model`` names (any other value: a file that must be a policy, else ``KeyError``)."""
    from gymnasium import spaces

    model = config.planner.model
    path = POLICY if model == "default" else Path(model)
    vehicle = vehicle_params(config)
    observer = Observer(N_VEHICLES, vehicle, config.sensors.range, normalize=True)
    policy = load_policy(path, observer.space, spaces.Discrete(len(META_ACTIONS)))
    return PPOPlanner(policy, observer, config.planner.v_ref)
