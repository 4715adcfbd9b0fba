"""Surrogate safety measures from SUMO's own SSM device on the ego (``sim.ssm``).

SUMO logs every encounter of the ego with another vehicle within ``RANGE`` (as its leader or its
follower, or crossing or merging at a junction) as a ``<conflict>`` with its extreme values:

- ``minTTC``: time to collision [s] = gap / closing speed, while the follower is faster;
- ``maxDRAC``: deceleration rate to avoid a crash [m/s^2] = closing speed^2 / (2 gap);
- ``PET``: post-encroachment time [s] between the two leaving and entering a conflict area of
  a junction (crossing or merging paths, from the junction's right-of-way); a road without
  such areas (a generated closure's straight joints) has none.

The thresholds are wide (TTC and PET below ``THRESHOLDS``' 100 s, any DRAC above 0), so that
every encounter counts and the run's extremes are the extremes of all of them.
:func:`run_measures` turns the device's file (:func:`read_conflicts`) into the summary's
columns: ``ttc_min_s``, ``drac_max_m_s2``, ``pet_min_s``, each with the other vehicle
(``ttc_min_foe``, ...) and the time (``ttc_min_t_s``, ...); None where no encounter gave a
value.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

RANGE = 50.0  # [m] the device's detection range
THRESHOLDS = "100 0 100"  # TTC [s], DRAC [m/s^2], PET [s] (module docstring)
# summary column -> (the device's element, +1: the largest value is the extreme, -1: the least,
# the stem of the columns of the other vehicle, ``<stem>_foe``, and of the time, ``<stem>_t_s``)
MEASURES = {
    "ttc_min_s": ("minTTC", -1, "ttc_min"),
    "drac_max_m_s2": ("maxDRAC", 1, "drac_max"),
    "pet_min_s": ("PET", -1, "pet_min"),
}


def sumo_options(path: Path, ego_id: str) -> list[str]:
    """SUMO's options that put the SSM device on ``ego_id``, writing to ``path``."""
    return [
        "--device.ssm.explicit", ego_id, "--device.ssm.measures", "TTC DRAC PET",
        "--device.ssm.thresholds", THRESHOLDS, "--device.ssm.range", str(RANGE),
        "--device.ssm.file", str(path),
    ]  # fmt: skip


def read_conflicts(path: Path | None) -> list[tuple[str, str, float, float | None]]:
    """The device's file at ``path`` as ``(foe, element, value, time)`` rows, one per measure
    SUMO gave a value for ("NA" left out); ``[]`` for None or a file SUMO never wrote."""
    if path is None or not Path(path).is_file():
        return []
    rows = []
    for conflict in ET.parse(path).getroot().iter("conflict"):
        for tag, _, _ in MEASURES.values():
            node = conflict.find(tag)
            value = _number(node.get("value")) if node is not None else None
            if value is not None:
                rows.append((conflict.get("foe"), tag, value, _number(node.get("time"))))
    return rows


def run_measures(
    conflicts: list[tuple[str, str, float, float | None]], collided_with: list[str] = ()
) -> dict:
    """The run's extremes (module docstring) of :func:`read_conflicts`' rows, and in
    ``ssm_box_overlaps`` how many encounters were left out: a time to collision of 0 with a
    vehicle the ego never touched.  SUMO's device places each vehicle's box along its lane
    from its front; an ego at an angle in the middle of a lane change then overlaps a
    neighbour's box along the lane where the true boxes are apart (once in coop-dense seed 38
    of the game tree), and the referee judges collisions on the true boxes
    (``collided_with``)."""
    out: dict = {}
    for column, (_, _, stem) in MEASURES.items():
        out[column] = out[f"{stem}_foe"] = out[f"{stem}_t_s"] = None
    out["ssm_box_overlaps"] = 0
    tags = {tag: (column, sign, stem) for column, (tag, sign, stem) in MEASURES.items()}
    for foe, tag, value, t in conflicts:
        if tag == "minTTC" and value <= 0.0 and foe not in collided_with:
            out["ssm_box_overlaps"] += 1
            continue
        column, sign, stem = tags[tag]
        if out[column] is None or sign * (value - out[column]) > 0:  # the first extreme
            out[column], out[f"{stem}_foe"], out[f"{stem}_t_s"] = value, foe, t
    return out


def _number(text: str | None) -> float | None:
    """SUMO's value, or None for its "NA" (and anything not finite)."""
    try:
        value = float(text)
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) else None
