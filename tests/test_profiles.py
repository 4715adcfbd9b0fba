"""The paper's method as a profile (``planner.profile=paper``) and each extension's switch."""

import dataclasses
import math

import numpy as np
import pytest

from cosim.config import RunConfig, apply_overrides
from cosim.planners import make_planner, nnmpc_params
from cosim.simulation import Simulation
from nnmpc.nnmpc import NNMPCParams
from nnmpc.profiles import EXTENSIONS, PROFILES, enabled_extensions, switched_off
from nnmpc.safety import three_circle_distance
from sumo_scenarios import get_scenario


def _params(*sets: str) -> NNMPCParams:
    return nnmpc_params(apply_overrides(RunConfig(scenario=get_scenario("agg-dense")), list(sets)))


def test_the_extended_profile_is_the_default_and_the_paper_profile_switches_everything_off():
    assert _params() == NNMPCParams()
    assert _params("planner.profile=extended") == NNMPCParams()
    paper = _params("planner.profile=paper")
    assert paper.lane_change_lookaheads == (12.0,) and paper.lane_change_speeds == ("faster",)
    assert paper.nudge_offsets == () and paper.source_speed == "faster"
    assert paper.eps_lat == paper.eps_lng == 1.0 and paper.ade_cap == math.inf
    assert paper.terminal_setback == 0.0 and not paper.terminal_cap
    assert paper.switch_margin == paper.path_margin == 0.0
    for flag in ("box_gap", "brake_reference", "margin_recovery", "hard_gap", "road_edge",
                 "standing_buffer", "predicted_heading"):  # fmt: skip
        assert getattr(paper, flag) is False, flag
    # Every extension switched back on, one at a time, ends at the default: the switches are
    # independent and together they are the whole difference.
    every = ",".join(EXTENSIONS)
    assert _params("planner.profile=paper", f"planner.add={every}") == NNMPCParams()
    assert _params(f"planner.drop={every}") == paper


@pytest.mark.parametrize("name", list(EXTENSIONS))
def test_each_extension_switches_only_its_own_fields(name):
    on = _params("planner.profile=paper", f"planner.add={name}")
    off = _params("planner.profile=paper")
    changed = {f.name for f in dataclasses.fields(NNMPCParams)
               if getattr(on, f.name) != getattr(off, f.name)}  # fmt: skip
    assert changed == set(EXTENSIONS[name])
    assert _params(f"planner.drop={name}") == dataclasses.replace(NNMPCParams(), **EXTENSIONS[name])


def test_profile_switches_refuse_unknown_names_and_contradictions():
    assert (
        enabled_extensions("paper") == () and enabled_extensions("extended") == PROFILES["extended"]
    )
    with pytest.raises(ValueError, match="unknown planner profile 'papers'"):
        apply_overrides(RunConfig(), ["planner.profile=papers"])
    with pytest.raises(ValueError, match="unknown planner extension.*'nudge'"):
        apply_overrides(RunConfig(), ["planner.add=nudge"])
    with pytest.raises(ValueError, match="both added and dropped: nudges"):
        apply_overrides(RunConfig(), ["planner.add=nudges", "planner.drop=nudges"])
    assert switched_off(PROFILES["extended"]) == {}


def test_the_paper_distance_is_the_circles_alone():
    # Side by side and offset by half a length: the circles miss the corners, so the paper's
    # g exceeds ours (which never overestimates the boxes' gap); in line both are the gap.
    ego, other = np.array([[0.0, 0.0]]), np.array([[[2.9, 2.3]]])
    args = (np.array([0.0]), 2.0, 0.9, other, np.array([[0.0]]), np.array([2.0]), np.array([0.9]))
    g_paper, _ = three_circle_distance(ego, *args, boxes=False)
    g_ours, _ = three_circle_distance(ego, *args)
    assert g_paper[0, 0] == pytest.approx(math.hypot(0.7, 2.3) - 1.8)  # nearest circles
    assert g_ours[0, 0] == pytest.approx(0.5)  # the boxes' true gap
    assert g_ours[0, 0] < g_paper[0, 0]
    line = (np.array([0.0]), 2.0, 0.9, np.array([[[6.5, 0.0]]]), np.array([[0.0]]),
            np.array([2.0]), np.array([0.9]))  # fmt: skip
    assert three_circle_distance(ego, *line, boxes=False)[0][0, 0] == pytest.approx(2.5)


def test_the_paper_profile_drives_a_closed_loop_run():
    """The paper's method in SUMO: it plans every step with its four intentions only."""
    cfg = apply_overrides(
        RunConfig(scenario=get_scenario("coop-sparse", 1)),
        ["planner.profile=paper", "planner.predictor=cv", "sim.time_limit=25",
         "sim.fcd_output=false"],
    )  # fmt: skip
    sim = Simulation(cfg, make_planner(cfg))
    sim.run_captured()
    assert sim.outcome in ("success", "timeout", "collision"), sim.detail
    names = {n for _, rec in sim.plan_records for n in rec.names}
    assert names <= {"target-12m-faster", "source", "accelerate", "decelerate", "brake"}
    assert {"target-12m-faster", "source", "accelerate", "decelerate"} <= names
