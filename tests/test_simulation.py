"""The co-simulation against the real SUMO (libsumo): coupling, geometry, tick order."""

import math

import libsumo
import numpy as np
import pytest

from cosim.planners import make_planner
from cosim.simulation import History, Simulation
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
            sim.tick()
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


def test_phases_called_out_of_order_raise():
    with Simulation(config("agg-dense"), KeepLanePlanner()) as sim:
        with pytest.raises(RuntimeError, match="out of order"):
            sim.plan()
        sim.observe()
        with pytest.raises(RuntimeError, match="out of order"):
            sim.integrate()


def test_only_one_simulation_per_process():
    with Simulation(config("agg-dense"), KeepLanePlanner()):
        with pytest.raises(RuntimeError, match="already running"):
            Simulation(config("agg-dense"), KeepLanePlanner()).start()
    # ... and the first one closed cleanly, so a new one starts.
    with Simulation(config("agg-dense"), KeepLanePlanner()) as sim:
        sim.tick()


def _follower_speeds(offset: float, seed: int, seconds: float = 12.0):
    """Speeds of the target-lane follower behind the ego while the ego holds ``offset``."""
    cfg = config("agg-sparse", seed=seed)
    with Simulation(cfg, OffsetPlanner(offset=offset, speed=1.0)) as sim:
        st = sim.state
        i = st.index(EGO_ID)
        f = follower_behind(sim, sim.target, st.s[i, sim.target] + 2.0)
        speeds, passed = [], False
        for _ in range(int(seconds / sim.dt)):
            sim.tick()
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
            sim.tick()
        assert sim.state.v[sim.state.index(EGO_ID)] > 0
        assert sim.outcome is None
