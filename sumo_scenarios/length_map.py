"""SUMO's position scale: a map of the road on which distances are SUMO's.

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
``SCALE_TOLERANCE``, positions go through a map ``W`` built along the reference chain (the
source lane's, vertices ``P_i`` of its lanes' shapes in driving order) in which every segment
is stretched along itself by its edge's ratio ``r_i``:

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

import numpy as np

from nnmpc.geometry import Polyline

# [1] an edge whose lanes are drawn longer or shorter than its length by more than this fraction
# turns the map on: 1 % is 1 m per 100 m; a user's custom length is usually far more
SCALE_TOLERANCE = 0.01
_MIN_SEGMENT = 1e-9  # [m] shorter segments are dropped, as Polyline drops them


def shape_ratio(shape_length: float, length: float) -> float:
    """An edge's ``length / drawn length`` (1 for an edge drawn without length)."""
    return length / shape_length if shape_length > _MIN_SEGMENT else 1.0


def disagrees(shape_length: float, length: float) -> bool:
    """Whether an edge's mean drawn lane length and its length differ by more than
    ``SCALE_TOLERANCE``."""
    return abs(shape_ratio(shape_length, length) - 1.0) > SCALE_TOLERANCE


class LengthMap:
    """The map ``W`` (module docstring) along a chain of lanes.

    ``shapes``: each lane's drawn shape (k_j, 2) [m] in driving order; ``ratios``: their edges'
    ratios (:func:`shape_ratio`); ``gaps``: SUMO's length [m] of the junction between lane j
    and j + 1 (the segment joining their shapes is stretched to it, or kept where it is 0).
    """

    def __init__(self, shapes: list[np.ndarray], ratios: list[float], gaps: list[float]) -> None:
        points, seg_ratios = [np.asarray(shapes[0][0], dtype=float)], []
        for j, shape in enumerate(shapes):
            for k, p in enumerate(np.asarray(shape, dtype=float)):
                step = float(np.linalg.norm(p - points[-1]))
                if step <= _MIN_SEGMENT:
                    continue
                bridge = k == 0  # the segment from the lane before, across its junction
                gap = gaps[j - 1] if bridge and j > 0 else 0.0
                seg_ratios.append((gap / step if gap > 0 else 1.0) if bridge else ratios[j])
                points.append(p)
        self.world = Polyline(np.array(points))
        # a lane of length 0 would fold the map: every segment keeps a millimetre per metre
        self.ratio = np.maximum(np.array(seg_ratios), 1e-3)
        seg = np.diff(self.world.points, axis=0) * self.ratio[:, None]
        self.map = Polyline(np.cumsum(np.vstack([self.world.points[:1], seg]), axis=0))
        self._tangent = seg / np.linalg.norm(seg, axis=1)[:, None]

    @classmethod
    def along(cls, shapes: list[np.ndarray], ratios: list[float], gaps: list[float],
              checked: list[float]) -> LengthMap | None:  # fmt: skip
        """The map along the reference chain (``shapes``, ``ratios``, ``gaps``), or None when
        every ratio of ``checked`` (the scenario's edges') is within ``SCALE_TOLERANCE`` of 1."""
        if all(abs(r - 1.0) <= SCALE_TOLERANCE for r in checked):
            return None
        return cls(shapes, ratios, gaps)

    def _convert(self, xy: np.ndarray, psi: np.ndarray, forward: bool):
        src, dst = (self.world, self.map) if forward else (self.map, self.world)
        xy = np.atleast_2d(np.asarray(xy, dtype=float))
        s, d = src.project(xy)
        i = src._segment(s)
        r = self.ratio[i] if forward else 1.0 / self.ratio[i]
        t = self._tangent[i]
        n = np.column_stack([-t[:, 1], t[:, 0]])
        out = dst.points[i] + (r * (s - src.s_knots[i]))[:, None] * t + d[:, None] * n
        if psi is None:
            return out, None
        psi = np.asarray(psi, dtype=float)
        theta = np.arctan2(t[:, 1], t[:, 0])
        rel = psi - theta
        return out, theta + np.arctan2(np.sin(rel), r * np.cos(rel))

    def to_map(self, xy: np.ndarray, psi: np.ndarray | None = None):
        """World points (n, 2) [m] and headings (n,) [rad] (or None) -> the map's."""
        return self._convert(xy, psi, forward=True)

    def to_world(self, xy: np.ndarray, psi: np.ndarray | None = None):
        """Map points (n, 2) [m] and headings (n,) [rad] (or None) -> the world's."""
        return self._convert(xy, psi, forward=False)
