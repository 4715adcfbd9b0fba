"""The Gymnasium environment: the co-simulation's world, driven by an agent's actions."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import cosim
import cosim.env
from cosim.env import EGO_FEATURES, ENV_ID, VEHICLE_FEATURES, RewardWeights


def _episode(env, seed, action, steps=10_000):
    obs, info = env.reset(seed=seed)
    out = [obs]
    rewards = []
    for _ in range(steps):
        obs, r, terminated, truncated, info = env.step(action)
        out.append(obs)
        rewards.append(r)
        if terminated or truncated:
            break
    return np.array(out), np.array(rewards), terminated, truncated, info


# physical units on purpose (RescaleAction gives [-1, 1]); the checker recommends otherwise
@pytest.mark.filterwarnings("ignore:.*symmetric and normalized")
def test_passes_gymnasium_checker_and_is_reproducible():
    env = gym.make(ENV_ID, scenario="coop-sparse", n_vehicles=4)
    check_env(env.unwrapped, skip_render_check=True)
    assert env.observation_space.shape == (len(EGO_FEATURES) + 4 * len(VEHICLE_FEATURES),)
    push = np.array([1.0, 0.02], dtype=np.float32)
    a = _episode(env, 11, push, steps=60)
    b = _episode(env, 11, push, steps=60)
    c = _episode(env, 12, push, steps=60)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert not np.array_equal(a[0][:5], c[0][:5])  # another seed, other traffic
    obs = a[0]
    assert all(env.observation_space.contains(o) for o in obs)
    # accelerating: speed and progress grow, and the reward's progress term shows it
    assert obs[-1][3] > obs[0][3] + 1.0 and obs[-1][0] > obs[0][0] + 3.0
    assert a[1].sum() > 0.0
    env.close()


def test_collision_terminates_and_time_limit_truncates():
    env = gym.make(ENV_ID, scenario="agg-dense", overrides={"sim.time_limit": 3.0})
    # standing still: nothing happens until the time limit
    _, _, terminated, truncated, info = _episode(env, 2, np.array([-5.0, 0.0], np.float32))
    assert truncated and not terminated and info["outcome"] == "timeout"
    assert info["t"] == pytest.approx(3.0)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2, np.float32))
    env.close()
    # full throttle straight on: into the broken car that closes the lane
    env = gym.make(ENV_ID, scenario="agg-dense")
    _, rewards, terminated, truncated, info = _episode(env, 2, np.array([3.0, 0.0], np.float32))
    assert terminated and not truncated and info["outcome"] == "collision"
    assert info["collided_with"]
    assert rewards[-1] < RewardWeights().collision + 1.0
    env.close()


def test_nnmpc_as_the_policy_reaches_the_goal_as_cosim_run_does():
    env = gym.make(ENV_ID, scenario="agg-dense", expert="nnmpc")
    obs, info = env.reset(seed=1)
    total = 0.0
    while True:
        obs, reward, terminated, truncated, info = env.step(info["expert_action"])
        total += reward
        if terminated or truncated:
            break
    assert terminated and info["outcome"] == "success"
    assert reward > RewardWeights().goal - 1.0 and total > 0.0
    assert obs[6] <= 0.0 and abs(obs[7]) < 1.0  # at the goal, in the target lane
    sim = env.unwrapped.simulation
    env.close()
    ref = cosim.run("agg-dense", planner="nnmpc", seed=1)
    assert ref.summary["completion_time_s"] == sim.referee.completion_time
    np.testing.assert_array_equal(sim.recorder.ego_log()["x_true"], ref.ego["x_true"])


def test_bad_arguments_are_refused():
    with pytest.raises(KeyError, match="no-such"):
        gym.make(ENV_ID, scenario="no-such")
    with pytest.raises(ValueError, match="'sumo'"):
        gym.make(ENV_ID, expert="sumo")
    with pytest.raises(ValueError, match="n_vehicles"):
        gym.make(ENV_ID, n_vehicles=-1)
    with pytest.raises(ValueError, match="sim.time_limit"):
        gym.make(ENV_ID, overrides={"sim.time_limit": -1})
    assert cosim.env.LaneChangeEnv is type(gym.make(ENV_ID).unwrapped)


def test_non_finite_or_misshapen_actions_are_refused_and_the_episode_goes_on():
    env = gym.make(ENV_ID, scenario="agg-dense", n_vehicles=2, overrides={"sim.time_limit": 5})
    env.reset(seed=3)
    for bad, needle in (
        ([np.nan, 0.0], "finite"), ([0.0, np.inf], "finite"), ([0.0], r"shape \(2,\)"),
        (np.zeros((2, 1)), r"shape \(2,\)"), ("fast", "numbers of shape"), (None, r"shape \(2,\)"),
    ):  # fmt: skip
        with pytest.raises(ValueError, match=needle):
            env.step(bad)
    obs, reward, *_ = env.step(np.zeros(2, dtype=np.float32))  # the refused ones changed nothing
    assert np.isfinite(obs).all() and np.isfinite(reward)
    env.close()


def test_render_draws_the_scene_as_an_rgb_array():
    env = gym.make(ENV_ID, scenario="coop-sparse", render_mode="rgb_array")
    env.reset(seed=4)
    first = env.render()
    for _ in range(40):
        env.step(np.array([2.0, 0.05], dtype=np.float32))
    later = env.render()
    assert first.dtype == np.uint8 and first.ndim == 3 and first.shape[2] == 3
    assert first.shape == later.shape and not np.array_equal(first, later)  # the scene moved
    env.close()
    quiet = gym.make(ENV_ID, scenario="coop-sparse")
    quiet.reset(seed=4)
    assert quiet.render() is None
    quiet.close()
    with pytest.raises(ValueError, match="render_mode"):
        cosim.env.LaneChangeEnv(render_mode="ansi")
