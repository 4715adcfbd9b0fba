"""The cooperativeness layer (zones A and B) over many staged encounters in the real SUMO."""

import numpy as np
import pytest

from cosim.simulation import Simulation
from sumo_scenarios import EGO_ID
from tests.helpers import OffsetPlanner, config, encounter_outcome, follower_behind, shift_ego

EGO_SPEED = 0.5  # [m/s] the ego creeps, so every follower comes up to it
N_ENCOUNTERS = 20  # for a rate (make test-slow)
N_ALWAYS = 10  # for what holds in every encounter (eta_c 0 or 1, zone A)
# Lateral offset of the ego's centre from the source lane's centre: with lane width 3.2 and
# width 1.8, 0.6 puts its edge 0.1 m short of the boundary (zone B for every eta_p in
# U(-0.15, 0.15) with zone_b_base 0.4); 1.2 puts 0.5 m across it (zone A: within 0.3 m of a
# 1.8 m wide driver's side); 0.9 puts 0.2 m across it, which leaves that driver room to pass.
ZONE_B_OFFSET = 0.6
ZONE_A_OFFSET = 1.2
SHALLOW_OFFSET = 0.9


def _stage(eta_c: float, offset: float, seed: int, zone_a: str = "path"):
    cfg = config(
        "coop-sparse", seed=seed,
        traffic={"eta_c_min": eta_c, "eta_c_max": eta_c},
        scenario={"ego_speed": EGO_SPEED}, sim={"zone_a": zone_a},
        sensors={"settled_start": False},  # the ego is moved after the start (shift_ego)
    )  # fmt: skip
    with Simulation(cfg, OffsetPlanner(offset=offset, speed=EGO_SPEED)) as sim:
        shift_ego(sim, offset)
        st = sim.state
        i = st.index(EGO_ID)
        # the first car whose front is behind the ego's centre (one beside its front is past)
        follower = follower_behind(sim, sim.target, st.s[i, sim.target])
        passed, v_min = encounter_outcome(sim, follower, seconds=12.0)
        encounters = [e for e in sim.coop.encounters if e.driver == follower and e.merger == EGO_ID]
        return passed, v_min, encounters, sim.outcome


def _rates(eta_c: float, offset: float, zone_a: str = "path", n: int = N_ALWAYS):
    stayed, drew_yield, zones = [], [], []
    for seed in range(n):
        passed, _, encs, outcome = _stage(eta_c, offset, seed, zone_a)
        assert outcome is None, f"seed {seed}: {outcome}"
        assert encs, f"seed {seed}: the follower never met the ego"
        stayed.append(not passed)
        drew_yield.append(any(e.yields for e in encs))
        zones.append({e.zone_start for e in encs})
    return np.mean(stayed), np.mean(drew_yield), zones


def test_cooperative_drivers_yield_in_zone_b():
    stayed, drew, zones = _rates(eta_c=1.0, offset=ZONE_B_OFFSET)
    assert all(z == {"B"} for z in zones)
    assert drew == 1.0  # eta_c = 1: every draw says yield
    assert stayed >= 0.9  # ... and the follower really stays behind the ego


def test_aggressive_drivers_ignore_zone_b_but_yield_in_zone_a():
    stayed, drew, zones = _rates(eta_c=0.0, offset=ZONE_B_OFFSET)
    assert all(z == {"B"} for z in zones)
    assert drew == 0.0 and stayed == 0.0  # nobody yields: every follower drives past
    stayed_a, _, zones_a = _rates(eta_c=0.0, offset=ZONE_A_OFFSET)
    assert all("A" in z for z in zones_a)
    assert stayed_a >= 0.9  # zone A forces the yield regardless of eta_c


def test_one_draw_per_encounter_not_per_step():
    passed, _, encs, _ = _stage(0.5, ZONE_B_OFFSET, seed=4)
    # Twelve seconds alongside the same follower: a handful of encounters at most, not 240.
    assert 1 <= len(encs) <= 3


@pytest.mark.slow  # a rate over 20 encounters: make test-slow
@pytest.mark.parametrize("eta_c", [0.5])
def test_partial_cooperativeness_yields_sometimes(eta_c):
    draws = []
    for seed in range(N_ENCOUNTERS):
        _, _, encs, _ = _stage(eta_c, ZONE_B_OFFSET, seed)
        draws.append(encs[0].yields)
    assert 0.15 <= np.mean(draws) <= 0.85


@pytest.mark.slow  # rates over 2 x 20 encounters: make test-slow
def test_with_the_path_rule_a_shallow_intrusion_leaves_aggressive_drivers_room_to_pass():
    # 0.2 m across the boundary is in the lane corridor (zone A with sim.zone_a = "lane") but
    # not in a 1.8 m wide driver's path, its side plus 0.3 m (zone B with the default "path"),
    # where an aggressive driver drives past instead of stopping beside the ego.
    stayed, _, zones = _rates(eta_c=0.0, offset=SHALLOW_OFFSET, zone_a="lane", n=N_ENCOUNTERS)
    assert all("A" in z for z in zones) and stayed >= 0.9
    stayed, drew, zones = _rates(eta_c=0.0, offset=SHALLOW_OFFSET, n=N_ENCOUNTERS)
    assert all(z == {"B"} for z in zones)
    assert drew == 0.0 and stayed == 0.0
