"""The Gymnasium environment: the co-simulation's world, driven by an agent's actions."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import cosim
import cosim.env
from cosim.env import EGO_FEATURES, ENV_ID, VEHICLE_FEATURES, RewardWeights
from cosim.meta_actions import META_ACTIONS, GapRule, blend_onto
from nnmpc.geometry import Polyline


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
    check_env(env.unwrapped)  # the render check too: its second environment takes libsumo over
    assert env.observation_space.shape == (len(EGO_FEATURES) + 4 * len(VEHICLE_FEATURES),)
    push = np.array([1.0, 0.02], dtype=np.float32)
    a = _episode(env, 11, push, steps=15)  # 3 s of 0.2 s decisions
    b = _episode(env, 11, push, steps=15)
    c = _episode(env, 12, push, steps=15)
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
        ([1j, 0.0], "real numbers"), ([True, False], "real numbers"), (["1", "2"], "real numbers"),
    ):  # fmt: skip
        with pytest.raises(ValueError, match=needle):
            env.step(bad)
    obs, reward, *_ = env.step(np.zeros(2, dtype=np.float32))  # the refused ones changed nothing
    assert np.isfinite(obs).all() and np.isfinite(reward)
    for seed in (True, 1.5, "3"):  # not a seed: refused, not run as seed 1
        with pytest.raises(ValueError, match="seed"):
            env.reset(seed=seed)
    env.close()


def test_render_draws_the_scene_as_an_rgb_array():
    env = gym.make(ENV_ID, scenario="coop-sparse", render_mode="rgb_array")
    env.reset(seed=4)
    first = env.render()
    for _ in range(10):  # 2 s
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


def test_one_step_is_a_decision_of_four_ticks_with_its_reward_terms_in_info():
    env = gym.make(ENV_ID, scenario="coop-sparse", overrides={"sensors.truth": True})
    _, info = env.reset(seed=5)
    obs, reward, *_, info = env.step(np.array([1.0, 0.0], np.float32))
    assert info["t"] == pytest.approx(0.2) and env.unwrapped.simulation.steps == 4
    assert reward == pytest.approx(sum(info["rewards"].values()))
    assert set(info["rewards"]) == {"progress", "jerk", "steer", "goal", "collision", "lane",
                                    "time"}  # fmt: skip
    assert info["rewards"]["lane"] == 0.0 == info["rewards"]["time"]  # shaping is off by default
    assert info["rewards"]["progress"] > 0.0 and -0.04 <= info["rewards"]["jerk"] < 0.0
    # sensors.truth: the agent sees the true state
    sim = env.unwrapped.simulation
    assert obs[3] == pytest.approx(sim.z_true[3], abs=1e-5)
    env.close()
    for bad in (0.0, 0.07, -0.2, float("nan")):
        with pytest.raises(ValueError, match="decision_period"):
            gym.make(ENV_ID, decision_period=bad)
    tick = gym.make(ENV_ID, scenario="coop-sparse", decision_period=0.05)
    tick.reset(seed=5)
    assert tick.step(np.zeros(2, np.float32))[-1]["t"] == pytest.approx(0.05)
    tick.close()


def test_coming_to_rest_under_full_brake_costs_no_more_than_the_comfort_limits():
    env = gym.make(ENV_ID, scenario="coop-sparse", overrides={"sim.time_limit": 6})
    _, rewards, terminated, truncated, info = _episode(env, 3, np.array([-9.0, 0.0], np.float32))
    assert truncated and info["outcome"] == "timeout"
    assert env.unwrapped.simulation.z_true[3] == 0.0  # it came to rest
    # per 0.2 s decision: at most 4 ticks of the jerk term at its limit (it was -81 in one tick)
    assert rewards.min() >= -4 * RewardWeights().jerk - 1e-9
    env.close()


def test_normalised_observations_and_discrete_meta_actions_drive_into_the_target_lane():
    env = gym.make(
        ENV_ID, scenario="coop-sparse", action_type="discrete", normalize=True,
        overrides={"sim.time_limit": 20},
    )  # fmt: skip
    check_env(env.unwrapped)
    assert env.action_space == gym.spaces.Discrete(6)
    assert env.observation_space.low.min() == -1.0 and env.observation_space.high.max() == 1.0
    obs, _ = env.reset(seed=2)
    d_target = obs[7]  # normalised offset of the target lane's centre from the ego
    assert d_target > 0.2
    for _ in range(5):
        obs, *_ = env.step(4)  # slower, five times: the reference speed 5 -> 0 m/s
    for _ in range(25):
        obs, *_ = env.step(0)
    assert abs(obs[3]) < 0.01  # standing (speed / 20 m/s)
    for action in [3] * 4 + [1] * 40:  # faster, then into the target lane
        obs, reward, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    # the trackers took it across: its centre within 0.8 m of the target lane's (a blind change
    # into a coop-sparse lane's traffic; the gap is the agent's to choose)
    assert abs(obs[7]) < 0.1 and info["outcome"] != "timeout"
    env.reset(seed=1)
    for bad in (7, -1, 1.5, True, "1"):
        with pytest.raises(ValueError, match="integer in"):
            env.step(bad)
    env.close()
    with pytest.raises(ValueError, match="action_type"):
        gym.make(ENV_ID, action_type="hybrid")
    with pytest.raises(ValueError, match="continuous"):
        gym.make(ENV_ID, expert="nnmpc", action_type="discrete")


def test_a_lane_change_blends_from_where_the_ego_is_onto_the_chosen_offset():
    line = Polyline(np.array([[0.0, 0.0], [100.0, 0.0]]))
    wps = np.column_stack([np.arange(0.0, 40.0, 2.0), np.zeros(20), np.full(20, 5.0)])
    out = blend_onto(line, wps, s0=0.0, d0=3.0, length=20.0, d_end=0.5)
    d = out[:, 1]
    assert d[0] == 3.0 and np.all(np.diff(d) <= 0) and np.allclose(d[wps[:, 0] >= 20.0], 0.5)
    slope = np.diff(d) / 2.0
    assert abs(slope[0]) < abs(slope).max() / 3  # it leaves along the road, not at a step
    assert np.array_equal(out[:, [0, 2]], wps[:, [0, 2]])  # only moved sideways


@pytest.mark.parametrize("scenario", ["coop-sparse", "agg-dense"])
def test_the_gap_rule_nudges_a_driver_into_yielding_then_merges(scenario):
    env = gym.make(ENV_ID, scenario=scenario, action_type="discrete",
                   overrides={"sensors.truth": True, "sim.ssm": False})  # fmt: skip
    rule = GapRule()
    obs, _ = env.reset(seed=2)
    used, yielding = set(), 0
    while True:
        action = rule(obs)
        used.add(META_ACTIONS[action])
        obs, _, terminated, truncated, info = env.step(action)
        yielding = max(yielding, info["yielding_drivers"])
        if terminated or truncated:
            break
    assert info["outcome"] == "success" and {"nudge", "target_lane"} <= used
    assert yielding >= 1  # the nudge put the ego in a target-lane driver's path: it yielded
    env.close()


def test_a_second_environment_takes_libsumo_over_and_the_first_says_so():
    first = gym.make(ENV_ID, scenario="coop-sparse")
    first.reset(seed=1)
    second = gym.make(ENV_ID, scenario="coop-sparse")
    second.reset(seed=2)
    with pytest.raises(RuntimeError, match="another environment's reset"):
        first.step(np.zeros(2, np.float32))
    second.step(np.zeros(2, np.float32))
    first.reset(seed=1)  # and back
    first.step(np.zeros(2, np.float32))
    first.close()
    second.close()


def test_the_env_benchmark_counts_ticks_over_episodes_of_random_actions():
    from cosim.studies.bench import env_rate

    res = env_rate(300)
    assert res["ticks"] >= 300 and res["episodes"] >= 1
    assert res["env_ticks_per_s"] > 0 and res["env_realtime_factor"] > 0


def test_several_environments_run_side_by_side_in_an_async_vector_env():
    from gymnasium.vector import AsyncVectorEnv

    presets = ("coop-sparse", "agg-dense")
    envs = AsyncVectorEnv([lambda s=s: gym.make(ENV_ID, scenario=s) for s in presets])
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (2, len(EGO_FEATURES) + 6 * len(VEHICLE_FEATURES))
    for _ in range(5):
        obs, rewards, terminated, truncated, infos = envs.step(
            np.tile(np.array([1.0, 0.0], np.float32), (2, 1))
        )
    assert np.isfinite(obs).all() and np.isfinite(rewards).all()
    assert not np.array_equal(obs[0], obs[1])  # two worlds, one per process
    envs.close()


def test_the_side_by_side_script_runs_both_environments(tmp_path):
    pytest.importorskip("highway_env")  # the optional extra "compare"
    from cosim.studies.env_compare import compare, plot

    res = compare(rounds=1, seconds=2.0)
    ours, theirs = res["cosim/LaneChange-v0"], res["highway-env merge-v0"]
    assert ours["decision_period_s"] == pytest.approx(0.2) and theirs["decision_period_s"] == 1.0
    assert res["ratio_sim_s_per_wall_s"] == pytest.approx(
        ours["sim_s_per_wall_s"] / theirs["sim_s_per_wall_s"]
    )
    assert len(res["runs"]) == 3  # ours at 0.05 and 0.1 s steps, and theirs
    plot(res, tmp_path / "speed.png")
    assert (tmp_path / "speed.png").stat().st_size > 1000


def test_the_shaping_terms_reward_moving_towards_the_target_lane_and_cost_time():
    env = gym.make(ENV_ID, scenario="coop-sparse", reward=RewardWeights(lane=1.0, time=0.5),
                   overrides={"sensors.truth": True})  # fmt: skip
    env.reset(seed=5)
    _, _, *_, info = env.step(np.array([0.0, 0.0], np.float32))
    assert info["rewards"]["time"] == pytest.approx(-0.5 * 0.2)
    lane = []
    for _ in range(5):  # steering left, towards the target lane
        *_, info = env.step(np.array([0.5, 0.15], np.float32))
        lane.append(info["rewards"]["lane"])
    assert sum(lane) > 0.1
    env.close()
