"""Our learning environment beside HighwayEnv's ``merge-v0``, on one core, in one process.

``python -m cosim.studies.env_compare [--rounds 5] [--seconds 60] [--out docs/env_speed.png]``
(``make env-compare``; needs the optional extra ``compare``: ``pip install -e '.[compare]'``).

Each round runs the environments in turn, with uniformly random actions, until each has
simulated ``--seconds`` of traffic, resets included: ``cosim/LaneChange-v0`` in its learning
world (``sensors.truth``; 0.2 s decisions of four 0.05 s SUMO steps, and of two 0.1 s steps
with ``sim.step_length=0.1``) and HighwayEnv's ``merge-v0`` as it comes (1 s decisions of
15 Hz steps).  It prints one JSON object (per
environment the median over the rounds of simulated seconds per wall second and of decisions
per wall second, and the ratio) and draws the rounds as a bar chart.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
import warnings
from pathlib import Path

import gymnasium as gym

from cosim.studies.bench import BENCH_SCENARIO, ENV_OVERRIDES, pin_to_one_core
from nnmpc.safe_write import save_figure_as

OURS = "cosim/LaneChange-v0"
THEIRS = "highway-env merge-v0"


def _ours(step: float) -> tuple[gym.Env, float]:
    from cosim.env import LaneChangeEnv

    env = LaneChangeEnv(BENCH_SCENARIO, overrides={**ENV_OVERRIDES, "sim.step_length": step})
    return env, env.decision_period


def _highway() -> tuple[gym.Env, float]:
    import highway_env  # noqa: F401 - registers merge-v0

    with warnings.catch_warnings():  # v0 is the version the comparison was asked against
        warnings.simplefilter("ignore", DeprecationWarning)
        env = gym.make("merge-v0")
    return env, 1.0 / env.unwrapped.config["policy_frequency"]


def rate(env: gym.Env, period: float, seconds: float, seed: int) -> dict:
    """Random actions until ``seconds`` are simulated: simulated s and decisions per wall s."""
    env.action_space.seed(seed)
    decisions, episode = 0, 0
    t0 = time.perf_counter()
    while decisions * period < seconds:
        env.reset(seed=seed + episode)
        episode += 1
        done = False
        while not done and decisions * period < seconds:
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            decisions += 1
            done = terminated or truncated
    wall = time.perf_counter() - t0
    return {"sim_s_per_wall_s": decisions * period / wall, "decisions_per_s": decisions / wall,
            "episodes": episode}  # fmt: skip


def compare(rounds: int, seconds: float) -> dict:
    """Both environments, alternating, ``rounds`` times (module docstring)."""
    cpu = pin_to_one_core()
    envs = {
        OURS: _ours(0.05),
        "cosim/LaneChange-v0, 0.1 s steps": _ours(0.1),
        THEIRS: _highway(),
    }
    runs: dict[str, list[dict]] = {name: [] for name in envs}
    for k in range(rounds):
        for name, (env, period) in envs.items():
            runs[name].append(rate(env, period, seconds, seed=100 * k))
    for env, _ in envs.values():
        env.close()
    out = {"cpu": cpu, "rounds": rounds, "simulated_s_per_round": seconds, "runs": runs}
    for name, rows in runs.items():
        out[name] = {
            "decision_period_s": envs[name][1],
            "sim_s_per_wall_s": statistics.median(r["sim_s_per_wall_s"] for r in rows),
            "decisions_per_s": statistics.median(r["decisions_per_s"] for r in rows),
        }
    for name in envs:
        if name != THEIRS:
            out[name]["ratio_to_highway_env"] = (
                out[name]["sim_s_per_wall_s"] / out[THEIRS]["sim_s_per_wall_s"]
            )
    out["ratio_sim_s_per_wall_s"] = out[OURS]["ratio_to_highway_env"]
    return out


def plot(res: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 3.4))
    names = list(res["runs"])
    for i, name in enumerate(names):
        values = [r["sim_s_per_wall_s"] for r in res["runs"][name]]
        ax.bar(i, res[name]["sim_s_per_wall_s"], color="0.75", label="median" if i == 0 else None)
        ax.plot([i] * len(values), values, "k.", label="rounds" if i == 0 else None)
        ax.text(i + 0.25, res[name]["sim_s_per_wall_s"], f"{res[name]['sim_s_per_wall_s']:.0f}x",
                ha="left", va="center")  # fmt: skip
    ax.set_xticks(range(len(names)), [f"{n}\n({res[n]['decision_period_s']:g} s decisions)"
                                      for n in names])  # fmt: skip
    ax.set_ylabel("simulated s per wall s")
    ratio = res["ratio_sim_s_per_wall_s"]
    rounds, seconds = res["rounds"], res["simulated_s_per_round"]
    ax.set_title(f"random actions, one core, {rounds} rounds of {seconds:g} s; "
                 f"0.05 s steps / merge-v0: {ratio:.1f}x")  # fmt: skip
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure_as(fig, path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--seconds", type=float, default=60.0, help="simulated per round")
    parser.add_argument("--out", type=Path, default=Path("docs/env_speed.png"))
    args = parser.parse_args(argv)
    if args.rounds < 1 or not args.seconds > 0:
        parser.error("--rounds must be >= 1 and --seconds > 0")
    res = compare(args.rounds, args.seconds)
    plot(res, args.out)
    print(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
