"""Outcomes against the real SUMO: staged collisions, presets, determinism."""

import json
import math

import libsumo
import numpy as np
import pytest

from cosim.planners import make_planner
from cosim.runner import run_to_dir
from cosim.simulation import Simulation
from sumo_scenarios import BROKEN_ID, EGO_ID, PRESETS
from tests.helpers import OffsetPlanner, config, shift_ego


def test_rear_end_collision_into_the_ego_is_reported_with_the_striker():
    cfg = config(
        "coop-sparse", seed=1, traffic={"eta_c_min": 0.0, "eta_c_max": 0.0},
        sensors={"settled_start": False},  # the ego is moved after the start (shift_ego)
    )  # fmt: skip
    with Simulation(cfg, OffsetPlanner(offset=3.2, speed=0.0)) as sim:
        st = sim.state
        i = st.index(EGO_ID)
        # Stage: put the ego, standing, into the middle of a gap of the target lane ...
        s_ego = st.s[i, sim.target]
        lane = sim.target
        fronts = sorted(
            (st.s[k, lane], st.ids[k]) for k in range(len(st.ids)) if st.lane[k] == lane
        )
        gaps = [
            (b[0] - a[0], a, b)
            for a, b in zip(fronts, fronts[1:], strict=False)
            if a[0] > s_ego - 30
        ]
        _, (s_back, striker), (s_front, _) = max(gaps[:4])
        shift_ego(sim, 3.2)
        sim.z_true[3] = 0.0
        along = (s_back + s_front) / 2 - s_ego
        sim.z_true[:2] += along * np.array([np.cos(sim.z_true[2]), np.sin(sim.z_true[2])])
        # ... and let the vehicle behind it drive blind (SUMO's safety checks off).
        libsumo.vehicle.setSpeedMode(striker, 0)
        libsumo.vehicle.setSpeed(striker, 6.0)
        for _ in range(400):
            sim.step()
            if sim.outcome:
                break
    assert sim.outcome == "collision"
    assert sim.referee.collided_with == [striker]
    assert sim.referee.collisions[0]["striker"] == striker
    # SUMO's own report agrees once the ego sits in the striker's lane.
    assert any({c["collider"], c["victim"]} == {striker, EGO_ID} for c in sim.bridge.collisions)


def test_ego_driving_into_the_broken_car_is_reported():
    cfg = config("agg-dense", seed=2)
    with Simulation(cfg, OffsetPlanner(offset=0.0, speed=6.0)) as sim:
        sim.run()
    assert sim.outcome == "collision"
    assert sim.referee.collided_with == [BROKEN_ID]
    assert sim.referee.collisions[0]["striker"] == EGO_ID
    summary = sim.summary(0.0)
    assert summary["collided_with"] == [BROKEN_ID] and summary["completion_time_s"] is None


@pytest.mark.parametrize("preset", list(PRESETS))
@pytest.mark.parametrize("planner", ["keep-lane", "sumo"])
def test_presets_run_to_an_outcome(preset, planner):
    cfg = config(preset, seed=11, planner={"name": planner})
    with Simulation(cfg, make_planner(cfg)) as sim:
        sim.run()
    assert sim.outcome in ("success", "collision", "timeout")
    if planner == "keep-lane":
        # The lane is closed: it can only stop and wait, behind the broken car, untouched.
        assert sim.outcome == "timeout"
        assert BROKEN_ID not in sim.referee.collided_with
        st = sim.state
        i, b = st.index(EGO_ID), st.index(BROKEN_ID)
        gap = st.s[b, sim.source] - st.s[i, sim.source] - 4.0
        assert 0.5 < gap < 4.0 and st.v[i] < 0.1
        # the timeout says why: it stood, never merged; and, with candidates, what blocked them
        detail = sim.summary(0.0)["detail"]
        assert "the ego moved 0.0 m, without having merged" in detail, detail
        t_end = sim.recorder.ego_rows[-1]["t"]
        sim.recorder.candidate_rows += [
            {"t": t_end - k, "candidate": "target-12m", "cost": math.nan, "chosen": False,
             "reject": "collision:broken@0.9s" if k % 4 else "terminal"}
            for k in range(8)
        ]  # fmt: skip
        detail = sim.summary(0.0)["detail"]
        assert "no lane change was feasible at 8 of its 8 planning steps" in detail, detail
        assert "rejected most often by collision:broken (75 %)" in detail, detail


def _strip(summary: dict) -> dict:
    return {
        k: v
        for k, v in summary.items()
        if k != "wall_time_s" and not k.startswith("planner_step_ms")
    }


def test_same_spec_and_seed_give_the_same_run(tmp_path):
    cfg = config("coop-dense", seed=7, planner={"name": "sumo"}, sim={"time_limit": 30.0})
    a = run_to_dir(cfg, tmp_path / "a")
    b = run_to_dir(cfg, tmp_path / "b")
    assert _strip(a) == _strip(b)
    assert _strip(json.loads((tmp_path / "a" / "summary.json").read_text())) == _strip(
        json.loads((tmp_path / "b" / "summary.json").read_text())
    )
    import pandas as pd

    ta = pd.read_parquet(tmp_path / "a" / "trajectories.parquet")
    tb = pd.read_parquet(tmp_path / "b" / "trajectories.parquet")
    pd.testing.assert_frame_equal(ta, tb)
    # A different seed is a different run.
    c = run_to_dir(
        config("coop-dense", seed=8, planner={"name": "sumo"}, sim={"time_limit": 30.0}),
        tmp_path / "c",
    )
    assert _strip(c) != _strip(a)


def test_noise_seeded_keep_lane_run_is_repeatable(tmp_path):
    cfg = config(
        "agg-sparse", seed=3, sim={"time_limit": 15.0}, sensors={"localization_scale": 2.0}
    )
    a = run_to_dir(cfg, tmp_path / "a")
    b = run_to_dir(cfg, tmp_path / "b")
    assert _strip(a) == _strip(b)


def test_driving_off_the_road_is_a_collision_with_its_edge():
    # Steer hard right out of the rightmost lane on a bend (libsumo itself would abort there).
    cfg = config("agg-dense", seed=0, road={"curvature": 0.01})
    with Simulation(cfg, OffsetPlanner(offset=-4.0, speed=3.0)) as sim:
        sim.run()
    assert sim.outcome == "collision" and sim.referee.collided_with == ["road-edge"]
