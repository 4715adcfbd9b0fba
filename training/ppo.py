"""``training ppo``: train the PPO baseline (stable-baselines3) in ``cosim/LaneChange-v0``.

Two stages.  First, unless ``demos`` is 0, behaviour cloning: ``demos`` episodes driven by the
gap-acceptance rule ``cosim.meta_actions.GapRule`` (a random meta-action instead for one decision
in ``EPSILON`` of them, so that the demonstrations also show how to recover from a poor
choice), and the policy network fitted to the rule's choices (cross-entropy) and its value
network to the discounted returns, ``BC_EPOCHS`` passes.  Then PPO, from that start, learns from
the environment's reward alone.

The four test presets, one drawn per episode, in ``cosim.rl.ENV_KWARGS``' environment
(discrete meta-actions, normalised observations, 0.2 s decisions) in the learning world: true
states (``sensors.truth``: no sensors or filters, the cost of which would halve the steps a
training gets) and no SSM device.  The planner meets the sensors and filters of ``cosim run``
in Table I.  ``--envs``
environments run in parallel, one process each (``SubprocVecEnv``: libsumo runs one simulation
per process).  PPO's defaults but ``n_steps`` (decisions per environment per update) and a
smaller network (``POLICY_NET``).  The output folder holds ``policy.zip`` (the policy),
``curve.csv`` (per finished episode: timesteps, return, length, outcome) and ``curve.png``.
"""

from __future__ import annotations

import csv
import io
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from cosim.meta_actions import META_ACTIONS, GapRule
from cosim.reward import RewardWeights
from cosim.rl import ENV_KWARGS
from nnmpc.safe_write import save_figure_as, write_own

PRESETS = ("coop-sparse", "coop-dense", "agg-sparse", "agg-dense")
OVERRIDES = {"sensors.truth": True, "sim.ssm": False, "sim.time_limit": 60.0}
POLICY_NET = [64, 64]
N_STEPS = 256
ENT_COEF = 0.01  # keeps exploring: without it the first policy learnt to wait out every run
# Shaping beside the environment's reward: 1 per metre towards the target lane's centre, and a
# small cost of time, so that waiting until the time limit is not the safest return (the first
# training, without them, never merged in 200 000 steps).
REWARD = RewardWeights(lane=1.0, time=0.05)
GAMMA = 0.99  # PPO's discount, also of the demonstrations' returns
EPSILON = 0.1  # share of the demonstrations' decisions taken at random (labelled by the rule)
BC_EPOCHS = 30
BC_LR = 1e-3
BC_BATCH = 256
# PPO after behaviour cloning: a small step and no entropy bonus (with 1e-4 and 0.01 the
# fine-tuned policy collided in 15-18 % of held-out runs, the clone in 5-7 %)
FINE_TUNE_LR = 3e-5  # (3e-4 from scratch)
FINE_TUNE_ENT_COEF = 0.0
# The training's scenario seeds start here, far from Table I's (0-99) and the other studies'
# (below 10 000), so that no evaluation replays traffic the policy was shown: the
# demonstrations from TRAINING_SEEDS + 100 000 seed, each PPO environment's first episode at
# 50 000 more (its later episodes draw theirs from its generator, in [0, 2^31)).
TRAINING_SEEDS = 10_000_000


def _demo_episode(job: tuple[int, str, int]) -> dict:
    """One episode of the gap rule in preset ``job[1]`` with scenario seed ``job[2]`` (job[0]
    seeds the random decisions): normalised observations (n, D), the rule's actions (n,), the
    discounted returns (n,) and the outcome."""
    import gymnasium as gym

    import cosim.env  # noqa: F401 - registers the environment

    index, preset, seed = job
    rng = np.random.default_rng(index)
    env = gym.make("cosim/LaneChange-v0", scenario=preset, overrides=OVERRIDES, reward=REWARD,
                   **ENV_KWARGS)  # fmt: skip
    observer = env.unwrapped.observer
    v = env.unwrapped.vehicle
    rule = GapRule(length=v.length, width=v.width)
    obs, _ = env.reset(seed=seed)
    rows, actions, rewards = [], [], []
    while True:
        label = rule(obs * observer.scale)  # the raw features, exact within the scales
        act = int(rng.integers(len(META_ACTIONS))) if rng.random() < EPSILON else label
        rows.append(obs)
        actions.append(label)
        obs, reward, terminated, truncated, info = env.step(act)
        rewards.append(reward)
        if terminated or truncated:
            break
    env.close()
    returns = np.zeros(len(rewards))
    acc = 0.0
    for k in range(len(rewards) - 1, -1, -1):
        acc = rewards[k] + GAMMA * acc
        returns[k] = acc
    return {"obs": np.array(rows, dtype=np.float32), "actions": np.array(actions),
            "returns": returns.astype(np.float32), "outcome": info["outcome"]}  # fmt: skip


def demonstrations(episodes: int, seed: int, workers: int, progress: bool = True) -> dict:
    """``episodes`` episodes of the gap rule, the four presets in turn, scenario seeds from
    ``TRAINING_SEEDS`` + ``seed`` * 100 000 on, on ``workers`` processes: the stacked ``obs``
    (N, D), ``actions`` (N,), ``returns`` (N,) and the outcomes' counts."""
    from tqdm import tqdm

    first = TRAINING_SEEDS + seed * 100_000
    jobs = [(first + k, PRESETS[k % len(PRESETS)], first + k) for k in range(episodes)]
    import multiprocessing

    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        done = list(tqdm(pool.map(_demo_episode, jobs), total=episodes, unit="episode",
                         desc="demonstrations", disable=not progress))  # fmt: skip
    outcomes: dict[str, int] = {}
    for d in done:
        outcomes[d["outcome"]] = outcomes.get(d["outcome"], 0) + 1
    return {key: np.concatenate([d[key] for d in done]) for key in ("obs", "actions", "returns")
            } | {"outcomes": outcomes}  # fmt: skip


def clone(model, demos: dict, seed: int, epochs: int = BC_EPOCHS) -> float:
    """Fit ``model``'s policy (a stable-baselines3 PPO) to the demonstrations: minimise
    -log pi(a_rule | o) + 0.5 (V(o) - G)^2 over ``epochs`` passes of Adam (``BC_LR``, batches
    of ``BC_BATCH``).  Returns the share of decisions where the policy's most likely action is
    the rule's."""
    import torch

    policy = model.policy
    obs = torch.as_tensor(demos["obs"])
    act = torch.as_tensor(demos["actions"])
    ret = torch.as_tensor(demos["returns"])
    opt = torch.optim.Adam(policy.parameters(), lr=BC_LR)
    gen = torch.Generator().manual_seed(seed)
    policy.set_training_mode(True)
    for _ in range(epochs):
        for idx in torch.randperm(len(obs), generator=gen).split(BC_BATCH):
            values, log_prob, _ = policy.evaluate_actions(obs[idx], act[idx])
            loss = -log_prob.mean() + 0.5 * torch.mean((values.flatten() - ret[idx]) ** 2)
            opt.zero_grad()
            loss.backward()
            opt.step()
    policy.set_training_mode(False)
    with torch.no_grad():
        chosen = policy.get_distribution(obs).distribution.probs.argmax(dim=1)
    return float((chosen == act).float().mean())


def _make_env(rank: int, seed: int):
    def make():
        import gymnasium as gym

        import cosim.env  # noqa: F401 - registers the environment

        env = gym.make("cosim/LaneChange-v0", scenario=list(PRESETS), overrides=OVERRIDES,
                       reward=REWARD, **ENV_KWARGS)  # fmt: skip
        env.reset(seed=TRAINING_SEEDS + seed * 100_000 + 50_000 + rank)
        return env

    return make


def train(
    out: Path, steps: int, seed: int, envs: int, demos: int = 0, progress: bool = True
) -> dict:
    """Behaviour cloning on ``demos`` episodes of the gap rule (none: from scratch), then PPO
    for ``steps`` decisions in all; returns the training's figures."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv
    from tqdm import tqdm

    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    figures: dict = {}
    if demos:  # before the environments start: the workers are fresh processes
        shown = demonstrations(demos, seed, envs, progress)
        figures = {"demo_episodes": demos, "demo_decisions": len(shown["actions"]),
                   "demo_outcomes": shown["outcomes"]}  # fmt: skip
    makers = [_make_env(k, seed) for k in range(envs)]
    venv = SubprocVecEnv(makers) if envs > 1 else DummyVecEnv(makers)
    rows: list[dict] = []

    class Curve(BaseCallback):
        """One row per finished episode; a progress bar over the timesteps."""

        def _on_training_start(self) -> None:
            batch = N_STEPS * envs  # PPO collects whole rollouts: the last one may pass steps
            total = -(-steps // batch) * batch
            self.bar = tqdm(total=total, unit="step", disable=not progress, desc="ppo")
            self.returns = np.zeros(envs)

        def _on_step(self) -> bool:
            self.bar.update(envs)
            self.returns += self.locals["rewards"]
            for k, done in enumerate(self.locals["dones"]):
                if done:
                    info = self.locals["infos"][k]
                    rows.append({"timesteps": self.num_timesteps, "return": self.returns[k],
                                 "outcome": info.get("outcome"), "t": info.get("t")})  # fmt: skip
                    self.returns[k] = 0.0
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

    model = PPO("MlpPolicy", venv, n_steps=N_STEPS, seed=seed, device="cpu", verbose=0,
                ent_coef=FINE_TUNE_ENT_COEF if demos else ENT_COEF,
                learning_rate=FINE_TUNE_LR if demos else 3e-4,
                gamma=GAMMA, policy_kwargs={"net_arch": POLICY_NET})  # fmt: skip
    if demos:
        figures["clone_agreement"] = clone(model, shown, seed)
        _save_policy(model, out / "cloned.zip")  # the policy before PPO, to compare with
    figures["before_ppo_s"] = time.perf_counter() - t0
    model.learn(total_timesteps=steps, callback=Curve())
    wall = time.perf_counter() - t0
    venv.close()
    _save_policy(model, out / "policy.zip")
    text = io.StringIO(newline="")
    writer = csv.DictWriter(text, fieldnames=["timesteps", "return", "outcome", "t"])
    writer.writeheader()
    writer.writerows(rows)
    write_own(out / "curve.csv", text.getvalue())
    plot_curve(rows, out / "curve.png", wall, steps, demos)
    return {"steps": steps, "envs": envs, "seed": seed, "wall_s": wall, "episodes": len(rows),
            **figures, "policy": str(out / "policy.zip")}  # fmt: skip


def plot_curve(
    rows: list[dict], path: Path, wall: float, steps: int, demos: int = 0, window: int = 50
) -> None:
    """The learning curve: each episode's return and success against the timesteps, with
    moving means over ``window`` episodes; ``wall`` [s] the whole training's time, ``demos``
    the episodes cloned before PPO."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = np.array([r["timesteps"] for r in rows], dtype=float)
    ret = np.array([r["return"] for r in rows], dtype=float)
    ok = np.array([r["outcome"] == "success" for r in rows], dtype=float)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    if len(rows):
        w = min(window, len(rows))
        kernel = np.ones(w) / w
        a1.plot(x, ret, ".", color="0.7", ms=2, label="episode")
        a1.plot(x[w - 1 :], np.convolve(ret, kernel, "valid"), "k", label=f"mean of {w}")
        a2.plot(x[w - 1 :], 100 * np.convolve(ok, kernel, "valid"), "k")
    a1.set_ylabel("return")
    a1.legend(loc="lower right", fontsize=8)
    a2.set_ylabel(f"success % (last {window})")
    a2.set_xlabel("decisions (0.2 s each), all environments")
    start = f"after cloning {demos} episodes of the gap rule" if demos else "from scratch"
    a1.set_title(f"PPO in cosim/LaneChange-v0 (four presets), {start}:\n{steps} decisions, "
                 f"{wall / 60:.0f} min in all", fontsize=10)  # fmt: skip
    fig.tight_layout()
    save_figure_as(fig, path, dpi=110)
    plt.close(fig)


def _save_policy(model, path: Path) -> None:
    """``model`` (stable-baselines3) saved as a policy zip at ``path``, never through a link."""
    buf = io.BytesIO()
    model.save(buf)
    write_own(path, buf.getvalue())
