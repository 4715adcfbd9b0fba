"""The length map ``W`` of ``sumo_scenarios.length_map``: positions along the source chain
stretched so that map distances are SUMO's lane positions (the equations are there)."""

from __future__ import annotations

import numpy as np

from nnmpc.geometry import Polyline
from sumo_scenarios.length_map import MIN_SEGMENT, SCALE_TOLERANCE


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
                if step <= MIN_SEGMENT:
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
