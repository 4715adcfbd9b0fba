"""SUMO's surrogate safety measures on the ego, checked against our own geometry."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import cosim
import cosim.env
from cosim.ssm import read_conflicts, run_measures
from cosim.studies.report import table_one


def _at(traj: pd.DataFrame, t: float, foe: str) -> tuple[float, float]:
    """Bumper-to-bumper gap [m] and closing speed [m/s] of the ego and ``foe`` at ``t``, from
    the true trajectories (the one behind closes on the one ahead)."""
    now = traj[np.isclose(traj["t"], t)].set_index("vehicle_id")
    e, f = now.loc["ego"], now.loc[foe]
    ahead = (f.x - e.x) * np.cos(e.heading) + (f.y - e.y) * np.sin(e.heading)
    gap = abs(ahead) - (e.length + f.length) / 2.0
    closing = e.speed - f.speed if ahead > 0 else f.speed - e.speed
    return gap, closing


def test_ttc_and_drac_agree_with_the_gap_and_closing_speed_of_our_geometry(tmp_path):
    res = cosim.run("agg-dense", seed=1, overrides={"planner.predictor": "cv"}, out=tmp_path)
    s = res.summary
    assert s["ttc_min_s"] is not None and s["drac_max_m_s2"] is not None
    gap, closing = _at(res.trajectories, s["ttc_min_t_s"], s["ttc_min_foe"])
    assert closing > 0 and s["ttc_min_s"] == pytest.approx(gap / closing, rel=0.02, abs=0.02)
    gap, closing = _at(res.trajectories, s["drac_max_t_s"], s["drac_max_foe"])
    assert s["drac_max_m_s2"] == pytest.approx(closing**2 / (2 * gap), rel=0.02, abs=0.02)
    # a generated road has no junction conflict areas: no PET
    assert s["pet_min_s"] is None and s["pet_min_foe"] is None
    row = table_one(pd.DataFrame([{**s, "planner": "nnmpc", "scenario": "agg-dense"}])).iloc[0]
    assert row["ttc_min"] == s["ttc_min_s"] and row["pet_n"] == 0


def test_a_run_into_the_broken_car_shows_a_small_ttc_and_a_careful_stop_a_larger_one():
    env = cosim.env.LaneChangeEnv("agg-dense", overrides={"sim.ssm": True})
    env.reset(seed=2)
    while True:  # full throttle straight on, into the broken car
        *_, terminated, truncated, info = env.step(np.array([3.0, 0.0], np.float32))
        if terminated or truncated:
            break
    assert info["outcome"] == "collision"
    sim = env.simulation
    crash = run_measures(sim.bridge.ssm_conflicts, sim.referee.collided_with)
    env.close()
    stop = cosim.run("agg-dense", planner="keep-lane", seed=2,
                     overrides={"sim.time_limit": 20}).summary  # fmt: skip
    assert crash["ttc_min_foe"] == "broken" and crash["ttc_min_s"] < 0.5
    assert stop["ttc_min_foe"] == "broken" and stop["ttc_min_s"] > 2 * crash["ttc_min_s"]
    assert crash["drac_max_m_s2"] > stop["drac_max_m_s2"]


def test_switched_off_and_unreadable_device_files_give_empty_columns(tmp_path):
    off = cosim.run("coop-sparse", planner="keep-lane", overrides={"sim.ssm": False,
                    "sim.time_limit": 2}).summary  # fmt: skip
    assert off["ttc_min_s"] is None and off["drac_max_foe"] is None
    log = tmp_path / "ssm.xml"
    log.write_text(
        '<SSMLog><conflict begin="0" end="3" ego="ego" foe="a">'
        '<minTTC time="1.00" value="4.00"/><maxDRAC time="1.5" value="0.50"/>'
        '<PET time="NA" value="NA"/></conflict>'
        '<conflict begin="2" end="5" ego="ego" foe="b">'
        '<minTTC time="2.50" value="2.00"/><maxDRAC time="NA" value="NA"/>'
        '<PET time="4.0" value="1.25"/></conflict></SSMLog>'
    )
    rows = read_conflicts(log)
    got = run_measures(rows)
    assert (got["ttc_min_s"], got["ttc_min_foe"], got["ttc_min_t_s"]) == (2.0, "b", 2.5)
    assert (got["drac_max_m_s2"], got["drac_max_foe"]) == (0.5, "a")
    assert (got["pet_min_s"], got["pet_min_foe"]) == (1.25, "b")
    assert read_conflicts(tmp_path / "missing.xml") == [] and read_conflicts(None) == []
    # a TTC of 0 with a vehicle the ego never touched: SUMO's lane-aligned boxes, left out
    overlap = [*rows, ("c", "minTTC", 0.0, 3.0)]
    assert run_measures(overlap)["ttc_min_s"] == 2.0
    assert run_measures(overlap)["ssm_box_overlaps"] == 1
    assert run_measures(overlap, collided_with=["c"])["ttc_min_s"] == 0.0


def test_sumos_lane_aligned_overlap_is_left_out_where_the_true_boxes_are_apart():
    # coop-dense seed 38, the game tree's rule: once in its lane change the ego, at an angle,
    # overlaps a neighbour's box along the lane in SUMO's reckoning (TTC 0) while the true
    # boxes are apart; the run succeeds without a collision.
    s = cosim.run("coop-dense", planner="game-tree-rule", seed=38).summary
    assert s["outcome"] == "success" and not s["collided_with"]
    assert s["ssm_box_overlaps"] >= 1 and s["ttc_min_s"] > 0.0
