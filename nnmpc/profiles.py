"""The NNMPC's extensions beyond the paper, each with its own switch, and the two profiles.

``paper`` is Algorithm 1 as the paper writes it (§III), with what any working implementation of
it must choose where the paper is silent (docs/design.md lists each against its sentence):

- four intentions: one lane-change spiral (towards v_ref), one source-lane spiral, constant
  acceleration, constant deceleration; the lane-change spiral ends 12 m ahead on the target
  lane's centre, or by the dead end when that is nearer, but never nearer than 6 m (the
  paper gives no end point);
- the three circles' distance >= eps_0 plus the real-time prediction error at every step, one
  eps_0 in every direction (0.5 m, chosen by a sweep);
- the terminal half-plane of slope delta_max through a terminal point on the target lane's
  boundary 3 m before the dead end (>= half the ego's length + eps_0), capped after it;
- Algorithm 1's loop condition: once the ego's centre is within eps_min = 0.5 m of the target
  lane's centre, lane keeping in the target lane takes over;
- speed tracking and the accelerate intention at 2 m/s^2 (the paper's Table I "Acc. max");
- the one addition the paper does not make: every planned box on the road (``road_edge``);
- the feasible candidate of least cost, else maximum brake and a straight wheel.

``extended`` (the default) adds every extension below.  An extension is off when its
:class:`nnmpc.nnmpc.NNMPCParams` fields take the values given here.

Candidates:

- ``variants``: three look-aheads (5, 8, 12 m) x four speed rules (hold, faster, slower, keep)
  for the lane change, instead of one spiral towards v_ref (the paper's future work);
- ``nudges``: spirals to 0.5 and 0.9 m off the source lane's centre towards the target lane;
- ``stop_profile``: the source-lane spiral able to stand before the terminal line (else it
  tracks v_ref and is discarded near the end by the terminal set);
- ``commitment``: keep the last choice within 5 %, and its path within 10 %, of the best cost;
- ``merge_first``: within 30 m of the dead end (``merge_room``), a feasible lane change that
  moves the ego towards the target lane wins over any candidate that is no lane change, and
  commitment never holds the ego farther from the target lane than the best candidate; once
  the ego's centre is across there, a feasible path in the target lane (also braking along
  it) wins over backing out; while it waits there for a gap, the ego stands 4 m farther back
  than the stop profile would (``wait_setback``: the target lane's gaps come from behind, and
  reach it sooner there).  Farther back the cost decides: on an on-ramp the free
  acceleration lane is the faster one;
- ``gentle_speed``: speed tracking and the accelerate intention at 1 m/s^2;
- ``keep_planning``: the NNMPC plans on in the target lane instead of handing over.

Safety rules:

- ``box_gap``: the distance with the circles' corner deficit and the boxes' edge normals
  (``nnmpc.safety``), else the paper's circle distance;
- ``lateral_buffer``: 1 m front and rear, 0.3 m across a vehicle's heading, instead of one
  eps_0 all round;
- ``margin_cap``: each part of the prediction-error buffer capped at 1.5 m;
- ``brake_reference``: a candidate is held to no stricter a bound than maximum braking meets,
  step by step;
- ``margin_recovery``: inside the margin already, a candidate may stay there but not get closer;
- ``hard_gap``: within 0.5 m of anything, a candidate must not get any closer;
- ``standing_buffer``: no front/rear buffer on the side of a vehicle predicted to stand where
  the ego is ahead of it;
- ``predicted_heading``: a predicted vehicle turns towards its predicted motion;
- ``terminal_line``: the terminal half-plane through a point on the source lane's centre 6.5 m
  before the dead end, capped at the lane boundary.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

# The paper profile's values where the paper is silent (docs/design.md, "The paper's method").
PAPER_EPS0 = 0.5  # [m] eps_0 in every direction: the sweep's best (docs/results.md)
PAPER_TERMINAL_SETBACK = 3.0  # [m] the terminal point: >= half the ego's length + eps_0
PAPER_HANDOVER = 0.5  # [m] eps_min of Algorithm 1's loop condition
# [m/s^2] speed tracking and the accelerate intention: the paper's Table I "Acc. max" is 0.68-0.83
# of full throttle (a_max = 3 m/s^2); at our 1 m/s^2 a lane change from standstill does not
# reach the terminal set within the horizon
PAPER_ACCEL = 2.0
PAPER_MIN_LOOKAHEAD = 6.0  # [m] the lane-change spiral ends by the dead end, at least this ahead

# name -> the NNMPCParams values that switch it off
EXTENSIONS: dict[str, dict[str, object]] = {
    "variants": {
        "lane_change_lookaheads": (12.0,),
        "lane_change_speeds": ("faster",),
        "lane_change_min_lookahead": PAPER_MIN_LOOKAHEAD,
    },  # fmt: skip
    "nudges": {"nudge_offsets": ()},
    "stop_profile": {"source_speed": "faster"},
    "commitment": {"switch_margin": 0.0, "path_margin": 0.0},
    "merge_first": {"merge_first": False},
    "box_gap": {"box_gap": False},
    "lateral_buffer": {"eps_lng": PAPER_EPS0, "eps_lat": PAPER_EPS0},  # one eps_0 all round
    "margin_cap": {"ade_cap": math.inf},
    "brake_reference": {"brake_reference": False},
    "margin_recovery": {"margin_recovery": False},
    "hard_gap": {"hard_gap": False},
    "standing_buffer": {"standing_buffer": False},
    "predicted_heading": {"predicted_heading": False},
    "terminal_line": {"terminal_setback": PAPER_TERMINAL_SETBACK, "terminal_at_boundary": True},
    "keep_planning": {"handover": PAPER_HANDOVER},
    "gentle_speed": {"accel": PAPER_ACCEL},
}
PROFILES: dict[str, tuple[str, ...]] = {"extended": tuple(EXTENSIONS), "paper": ()}


def enabled_extensions(
    profile: str, add: Iterable[str] = (), drop: Iterable[str] = ()
) -> tuple[str, ...]:
    """The extensions on: the profile's, plus ``add``, minus ``drop`` (in ``EXTENSIONS``
    order).  ``ValueError`` naming an unknown profile or extension, or one both added and
    dropped."""
    if profile not in PROFILES:
        raise ValueError(
            f"unknown planner profile {profile!r}; choose one of {', '.join(PROFILES)}"
        )
    add, drop = tuple(add), tuple(drop)
    unknown = [name for name in (*add, *drop) if name not in EXTENSIONS]
    if unknown:
        raise ValueError(
            f"unknown planner extension(s) {', '.join(map(repr, unknown))}; "
            f"choose from {', '.join(EXTENSIONS)}"
        )
    both = sorted(set(add) & set(drop))
    if both:
        raise ValueError(f"planner extension(s) both added and dropped: {', '.join(both)}")
    on = (set(PROFILES[profile]) | set(add)) - set(drop)
    return tuple(name for name in EXTENSIONS if name in on)


def switched_off(enabled: Iterable[str]) -> dict[str, object]:
    """The NNMPCParams values of every extension not in ``enabled``."""
    enabled = set(enabled)
    values: dict[str, object] = {}
    for name, off in EXTENSIONS.items():
        if name not in enabled:
            values.update(off)
    return values
