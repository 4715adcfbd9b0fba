"""The NNMPC's extensions beyond the paper, each with its own switch, and the two profiles.

``paper`` is the method as the paper writes it (§III): four intentions, one spiral each for the
lane change and the source lane, the safety bound on the three circles' distance at every step
(the default buffer eps_0 plus the real-time prediction error, along and across each vehicle's
heading), the terminal half-plane through the dead end, the feasible candidate of least cost.
``extended`` (the default) adds every extension below.  An extension is off when its
:class:`nnmpc.nnmpc.NNMPCParams` fields take the values given here.

Candidates:

- ``variants``: three look-aheads (5, 8, 12 m) x four speed rules (hold, faster, slower, keep)
  for the lane change, instead of one spiral (12 m) towards v_ref (the paper's future work);
- ``nudges``: spirals to 0.5 and 0.9 m off the source lane's centre towards the target lane;
- ``stop_profile``: the source-lane spiral able to stand before the terminal line (else it
  tracks v_ref and is discarded near the end by the terminal set);
- ``commitment``: keep the last choice within 5 %, and its path within 10 %, of the best cost.

Safety rules:

- ``box_gap``: the distance with the circles' corner deficit and the boxes' edge normals
  (``nnmpc.safety``), else the paper's circle distance;
- ``lateral_buffer``: a 0.3 m default buffer across a vehicle's heading, else eps_0 = 1 m in
  every direction;
- ``margin_cap``: each part of the prediction-error buffer capped at 1.5 m;
- ``brake_reference``: a candidate is held to no stricter a bound than maximum braking meets,
  step by step;
- ``margin_recovery``: inside the margin already, a candidate may stay there but not get closer;
- ``hard_gap``: within 0.5 m of anything, a candidate must not get any closer;
- ``road_edge``: every planned box on the road;
- ``standing_buffer``: no front/rear buffer on the side of a vehicle predicted to stand where
  the ego is ahead of it;
- ``predicted_heading``: a predicted vehicle turns towards its predicted motion;
- ``terminal_line``: the terminal half-plane through a point 6.5 m before the dead end, capped at
  the lane boundary, else through the dead end itself.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

# name -> the NNMPCParams values that switch it off
EXTENSIONS: dict[str, dict[str, object]] = {
    "variants": {"lane_change_lookaheads": (12.0,), "lane_change_speeds": ("faster",)},
    "nudges": {"nudge_offsets": ()},
    "stop_profile": {"source_speed": "faster"},
    "commitment": {"switch_margin": 0.0, "path_margin": 0.0},
    "box_gap": {"box_gap": False},
    "lateral_buffer": {"eps_lat": 1.0},  # the paper's eps_0, the default eps_lng
    "margin_cap": {"ade_cap": math.inf},
    "brake_reference": {"brake_reference": False},
    "margin_recovery": {"margin_recovery": False},
    "hard_gap": {"hard_gap": False},
    "road_edge": {"road_edge": False},
    "standing_buffer": {"standing_buffer": False},
    "predicted_heading": {"predicted_heading": False},
    "terminal_line": {"terminal_setback": 0.0, "terminal_cap": False},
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
    values: dict[str, object] = {}
    for name, off in EXTENSIONS.items():
        if name not in set(enabled):
            values.update(off)
    return values
