"""The co-simulation against the real SUMO (libsumo): coupling, geometry, the loop."""

import math

import libsumo
import numpy as np
import pytest

from cosim.perception import History
from cosim.planners import make_planner
from cosim.simulation import Simulation
from nnmpc.keep_lane import KeepLanePlanner
from sumo_scenarios import BROKEN_ID, EGO_ID, RoadSpec
from tests.helpers import OffsetPlanner, config, follower_behind

ROADS = {
    "theta0": RoadSpec(),
    "theta35": RoadSpec(heading_deg=35.0),
    "theta-120": RoadSpec(heading_deg=-120.0),
    "three-lanes": RoadSpec(lanes=3, heading_deg=35.0),
    "curved": RoadSpec(curvature=0.004, heading_deg=-120.0),
    "sharp-bend-right": RoadSpec(curvature=-0.015),
}


@pytest.mark.parametrize("road", ROADS.values(), ids=ROADS.keys())
def test_lane_shapes_place_ego_broken_car_and_goal(road):
    cfg = config("coop-sparse", seed=1, road=road.__dict__)
    with Simulation(cfg, KeepLanePlanner()) as sim:
        st = sim.state
        i, b = st.index(EGO_ID), st.index(BROKEN_ID)
        assert st.lane[i] == sim.source and abs(st.d[i, sim.source]) < 0.1  # chords of a bend
        assert st.lane[b] == sim.source
        # Spacing along the source lane as SUMO measures it (lane length, not drawn length).
        gap_sumo = libsumo.vehicle.getDrivingDistance(
            EGO_ID, libsumo.vehicle.getRoadID(BROKEN_ID), libsumo.vehicle.getLanePosition(BROKEN_ID)
        )
        assert gap_sumo == pytest.approx(30.0, abs=0.3)
        # The dead end is the broken car's rear as SUMO has it.
        front = np.array(libsumo.vehicle.getPosition(BROKEN_ID))
        rear = front - 4.0 * np.array([np.cos(st.psi[b]), np.sin(st.psi[b])])
        assert np.linalg.norm(sim.context.dead_end - rear) < 0.05
        s_goal, d_goal = sim.road.lanes[sim.target].project(sim.context.goal[None])
        assert abs(d_goal[0]) < 0.05
        # 50 m ahead along the target lane, within the bend's inner/outer length difference.
        tol = 0.5 + 50.0 * abs(road.curvature) * cfg.scenario.road.lane_width
        assert s_goal[0] - st.s[i, sim.target] == pytest.approx(50.0, abs=tol)
        # The ego points along its lane: the spec's heading on a straight road.
        lane_heading = sim.road.lanes[sim.source].heading_at(st.s[i : i + 1, sim.source])[0]
        expected = math.radians(road.heading_deg) if road.curvature == 0 else lane_heading
        # (on a bend the lane is a chain of 5 m chords: their heading lags the tangent)
        assert math.cos(st.psi[i] - expected) > math.cos(0.02 + 5.0 * abs(road.curvature))
        # Other lanes' traffic is where the lanes are: every vehicle is on some lane.
        assert np.all(st.lane >= 0)
        for _ in range(40):
            sim.step()
        # What SUMO reports for the ego (front bumper -> centre) is the pose we integrated.
        i = sim.state.index(EGO_ID)
        assert np.linalg.norm(sim.state.xy[i] - sim.z_true[:2]) < 1e-3
        assert sim.state.lane[i] == sim.source


def test_history_keeps_the_last_samples_oldest_first():
    hist = History(3)
    assert hist.array().shape == (0, 2)
    for k in range(7):
        hist.append(np.array([k, -k], dtype=float))
        expect = np.array([[j, -j] for j in range(max(0, k - 2), k + 1)], dtype=float)
        np.testing.assert_array_equal(hist.array(), expect)
        assert len(hist) == len(expect)
    out = hist.array()
    out[:] = 0.0  # a copy: the planner may keep it
    assert hist.array()[-1, 0] == 6.0


def test_a_step_outside_a_running_simulation_raises():
    sim = Simulation(config("agg-dense", sim={"time_limit": 0.1}), KeepLanePlanner())
    with pytest.raises(RuntimeError, match="not running"):
        sim.step()  # not started
    with sim:
        sim.run()
        assert sim.outcome == "timeout"
        with pytest.raises(RuntimeError, match="a run ends once"):
            sim.step()


def test_only_one_simulation_per_process():
    with Simulation(config("agg-dense"), KeepLanePlanner()):
        with pytest.raises(RuntimeError, match="already running"):
            Simulation(config("agg-dense"), KeepLanePlanner()).start()
    # ... and the first one closed cleanly, so a new one starts.
    with Simulation(config("agg-dense"), KeepLanePlanner()) as sim:
        sim.step()


def _follower_speeds(offset: float, seed: int, seconds: float = 12.0):
    """Speeds of the target-lane follower behind the ego while the ego holds ``offset``."""
    cfg = config("agg-sparse", seed=seed)
    with Simulation(cfg, OffsetPlanner(offset=offset, speed=1.0)) as sim:
        st = sim.state
        i = st.index(EGO_ID)
        f = follower_behind(sim, sim.target, st.s[i, sim.target] + 2.0)
        speeds, passed = [], False
        for _ in range(int(seconds / sim.dt)):
            sim.step()
            st = sim.state
            k, e = st.index(f), st.index(EGO_ID)
            speeds.append(st.v[k])
            passed |= st.s[k, sim.target] - 2.0 > st.s[e, sim.target] + 2.0
        return np.array(speeds), passed, sim.outcome


def test_follower_brakes_for_an_ego_half_across_the_boundary():
    # Centre on the boundary: half the ego's width is in the target lane (zone A).
    half_across, passed, outcome = _follower_speeds(offset=1.6, seed=3)
    assert outcome is None  # no collision
    # It falls in behind the ego, which creeps at 1 m/s, instead of driving through it.
    assert not passed and half_across.min() < 0.5 * half_across[0]
    assert half_across[-40:].max() < 1.3
    # Staying in its lane, the ego is no obstacle: the follower drives past at its own speed.
    in_lane, passed_in_lane, _ = _follower_speeds(offset=0.0, seed=3)
    assert passed_in_lane and in_lane.min() > 0.8 * in_lane[0]


def test_sumo_drives_the_ego_for_the_sumo_planner():
    cfg = config("coop-sparse", seed=2, planner={"name": "sumo"})
    with Simulation(cfg, make_planner(cfg)) as sim:
        assert libsumo.vehicle.getSpeedMode(EGO_ID) != 0
        for _ in range(100):
            sim.step()
        assert sim.state.v[sim.state.index(EGO_ID)] > 0
        assert sim.outcome is None


def _two_lanes(t: float, cars: dict[str, tuple[float, float]]):
    """A straight two-lane road along +x (lanes at y = 0 and 3.2) and cars (x, y) on it."""
    from cosim.traffic import RoadGeometry, TrafficState
    from nnmpc.geometry import Polyline

    road = RoadGeometry(
        (Polyline(np.array([[0.0, 0.0], [300.0, 0.0]])),
         Polyline(np.array([[0.0, 3.2], [300.0, 3.2]]))), 3.2,
    )  # fmt: skip
    n = len(cars)
    return TrafficState.build(
        t, list(cars), list(cars.values()), np.zeros(n), np.full(n, 3.0), np.full(n, 4.0),
        np.full(n, 1.8), road,
    )  # fmt: skip


def test_the_referee_alone_judges_states_from_true_geometry():
    """No SUMO: the referee takes a state and the ego's true pose and gives the outcome."""
    from cosim.referee import ROAD_EDGE_ID, Referee
    from nnmpc.vehicle import BicycleParams

    def judge(cars, z, t=1.0, off_road=False, sumo_drove_off=False):
        ref = Referee(BicycleParams(), time_limit=10.0, target=1)
        ref.goal_s = 100.0
        ref.check(_two_lanes(t, cars), np.array(z, dtype=float), off_road, sumo_drove_off)
        return ref

    ego = (50.0, 0.0)
    assert judge({EGO_ID: ego, "a": (60.0, 0.0)}, [50.0, 0.0, 0.0, 3.0]).outcome is None
    hit = judge({EGO_ID: ego, "a": (53.5, 0.0)}, [50.0, 0.0, 0.0, 3.0])  # 0.5 m of overlap
    assert hit.outcome == "collision" and hit.collisions[0] == {
        "t": 1.0,
        "other": "a",
        "striker": EGO_ID,
    }
    rear_end = judge({EGO_ID: ego, "b": (46.5, 0.0)}, [50.0, 0.0, 0.0, 3.0])
    assert rear_end.collided_with == ["b"] and rear_end.collisions[0]["striker"] == "b"
    edge = judge({EGO_ID: ego}, [50.0, 0.0, 0.0, 3.0], off_road=True)
    assert edge.outcome == "collision" and edge.collided_with == [ROAD_EDGE_ID]
    goal = judge({EGO_ID: (100.0, 3.2)}, [100.0, 3.2, 0.0, 3.0], t=7.0)
    assert goal.outcome == "success" and goal.completion_time == 7.0
    assert judge({EGO_ID: (100.0, 0.0)}, [100.0, 0.0, 0.0, 3.0]).outcome is None  # wrong lane
    # Passing the broken car (front at 70 m) outside the target lane, then changing into it
    # beyond: the goal is reached, but without a merge.
    ref = Referee(BicycleParams(), time_limit=10.0, target=1)
    ref.goal_s, ref.closure_s = 100.0, 70.0
    for t, x in ((5.0, 80.0), (7.0, 100.0)):
        assert ref.outcome is None and not ref.merged
        ref.check(_two_lanes(t, {EGO_ID: (x, 3.2)}), np.array([x, 3.2, 0.0, 3.0]), False, False)
    assert ref.outcome == "timeout" and "without merging" in ref.detail
    assert ref.completion_time is None
    merged = Referee(BicycleParams(), time_limit=10.0, target=1)
    merged.goal_s, merged.closure_s = 100.0, 70.0
    for t, x in ((5.0, 60.0), (7.0, 100.0)):
        merged.check(_two_lanes(t, {EGO_ID: (x, 3.2)}), np.array([x, 3.2, 0.0, 3.0]), False, False)
    assert merged.outcome == "success" and merged.completion_time == 7.0
    assert judge({EGO_ID: ego}, [50.0, 0.0, 0.0, 3.0], t=10.0).outcome == "timeout"
    assert judge({"a": ego}, [50.0, 0.0, 0.0, 3.0]).outcome == "error"
    assert judge({"a": ego}, [50.0, 0.0, 0.0, 3.0], sumo_drove_off=True).outcome == "timeout"


def test_perception_alone_tracks_what_is_in_range_and_forgets_what_is_not():
    """No SUMO: noisy fixes of a state in, filtered tracks with histories out."""
    from cosim.config import SensorConfig
    from cosim.perception import TRACK_TIMEOUT, Perception
    from nnmpc.geometry import Polyline
    from nnmpc.vehicle import BicycleParams

    per = Perception(SensorConfig(), BicycleParams(), np.random.default_rng(0), dt=0.05)
    z = np.array([50.0, 0.0, 0.0, 3.0])
    per.start(z, Polyline(np.array([[0.0, 0.0], [300.0, 0.0]])))
    far = 50.0 + SensorConfig().range + 5.0
    for k in range(10):
        t = 0.05 * k
        st = _two_lanes(t, {EGO_ID: (50.0, 0.0), "near": (60.0, 3.2), "far": (far, 0.0)})
        per.observe(st, 0, z, np.zeros(2))
    ids, poses = per.current_tracks(t)
    assert ids == ["near"] and np.hypot(*(poses[0, :2] - [60.0, 3.2])) < 1.0
    (agent,) = per.agents(t)
    assert agent.history.shape == (10, 2) and agent.length == 4.0
    assert np.hypot(*(per.ego_estimate[:2] - z[:2])) < 1.0
    later = t + TRACK_TIMEOUT + 0.1  # "near" has gone out of sight
    per.observe(_two_lanes(later, {EGO_ID: (50.0, 0.0)}), 0, z, np.zeros(2))
    assert per.current_tracks(later)[0] == [] and not per.tracks
