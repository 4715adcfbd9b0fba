"""SUMO's position scale: when a network's drawing and its lengths disagree.

A lane's ``length`` in a SUMO network need not be the length of its drawn ``shape``: netedit
lets a user give an edge any length (a 7.6 km motorway drawn 875 m long), and on a bend the
lanes of an edge share one length while their shapes differ.  SUMO's drivers keep gaps in lane
positions (``length`` metres from end to end); the drawing only places them, at the fraction
``pos / length`` of the shape.  Our planner, referee and collision checks work on positions in
the plane, so where the two disagree they would see cars 30 m apart in SUMO 3.5 m apart.

On a bend the inner lane is drawn shorter than the outer one and SUMO gives both the length of
the edge's centre line: a lane's error there is its own and the drawing is what SUMO shows.  A
custom length stretches a whole edge.  So an edge's ratio is its length over the mean drawn
length of its lanes, and where some edge's ratio differs from 1 by more than
``SCALE_TOLERANCE``, positions go through a map ``W`` (``cosim.length_map.LengthMap``) built
along the reference chain (the source lane's, vertices ``P_i`` of its lanes' shapes in
driving order) in which every segment is stretched along itself by its edge's ratio ``r_i``:

    Q_0 = P_0,    Q_{i+1} = Q_i + r_i (P_{i+1} - P_i).

A point with Frenet coordinates (s, d) on segment ``i`` of ``P`` maps to

    W(x) = Q_i + r_i (s - S_i) t_i + d n_i,

(``S_i`` the arc length of ``P`` at vertex ``i``, ``t_i`` and ``n_i`` the segment's unit tangent
and left normal, which stretching leaves unchanged); a direction with components (a, b) along
(t_i, n_i) maps to (r_i a, b).  Along the reference chain map distances are then SUMO's lane
positions; across it they are unchanged.  ``to_world`` is the inverse (project on ``Q``).
Beyond the chain's ends the end segments extend.  Where every lane agrees, no map is made and
positions are SUMO's own coordinates, unchanged to the bit.
"""

from __future__ import annotations

# [1] an edge whose lanes are drawn longer or shorter than its length by more than this fraction
# turns the map on: 1 % is 1 m per 100 m; a user's custom length is usually far more
SCALE_TOLERANCE = 0.01
MIN_SEGMENT = 1e-9  # [m] shorter segments are dropped, as Polyline drops them


def shape_ratio(shape_length: float, length: float) -> float:
    """An edge's ``length / drawn length`` (1 for an edge drawn without length)."""
    return length / shape_length if shape_length > MIN_SEGMENT else 1.0


def disagrees(shape_length: float, length: float) -> bool:
    """Whether an edge's mean drawn lane length and its length differ by more than
    ``SCALE_TOLERANCE``."""
    return abs(shape_ratio(shape_length, length) - 1.0) > SCALE_TOLERANCE
