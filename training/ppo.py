"""``training ppo``: train the PPO baseline (stable-baselines3) in ``cosim/LaneChange-v0``.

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
import time
from pathlib import Path

import numpy as np

from cosim.reward import RewardWeights
from cosim.rl import ENV_KWARGS

PRESETS = ("coop-sparse", "coop-dense", "agg-sparse", "agg-dense")
OVERRIDES = {"sensors.truth": True, "sim.ssm": False, "sim.time_limit": 60.0}
POLICY_NET = [64, 64]
N_STEPS = 256
ENT_COEF = 0.01  # keeps exploring: without it the first policy learnt to wait out every run
# Shaping beside the environment's reward: 1 per metre towards the target lane's centre, and a
# small cost of time, so that waiting until the time limit is not the safest return (the first
# training, without them, never merged in 200 000 steps).
REWARD = RewardWeights(lane=1.0, time=0.05)


def _make_env(rank: int, seed: int):
    def make():
        import gymnasium as gym

        import cosim.env  # noqa: F401 - registers the environment

        env = gym.make("cosim/LaneChange-v0", scenario=list(PRESETS), overrides=OVERRIDES,
                       reward=REWARD, **ENV_KWARGS)  # fmt: skip
        env.reset(seed=seed + 1000 * rank)
        return env

    return make


def train(out: Path, steps: int, seed: int, envs: int, progress: bool = True) -> dict:
    """Train for ``steps`` decisions in all; returns the training's figures."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv
    from tqdm import tqdm

    out.mkdir(parents=True, exist_ok=True)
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
                ent_coef=ENT_COEF, policy_kwargs={"net_arch": POLICY_NET})  # fmt: skip
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps, callback=Curve())
    wall = time.perf_counter() - t0
    venv.close()
    model.save(str(out / "policy.zip"))
    with open(out / "curve.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=["timesteps", "return", "outcome", "t"])
        writer.writeheader()
        writer.writerows(rows)
    plot_curve(rows, out / "curve.png", wall, steps)
    return {"steps": steps, "envs": envs, "seed": seed, "wall_s": wall, "episodes": len(rows),
            "policy": str(out / "policy.zip")}  # fmt: skip


def plot_curve(rows: list[dict], path: Path, wall: float, steps: int, window: int = 50) -> None:
    """The learning curve: each episode's return and success against the timesteps, with
    moving means over ``window`` episodes."""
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
    a1.set_title(f"PPO in cosim/LaneChange-v0, four presets: {steps} steps in {wall / 60:.0f} min")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
