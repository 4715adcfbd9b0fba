"""Plane geometry shared by the planner and the co-simulation: lane polylines and vehicle boxes.

Frame: project frame, metres, angles in radians counter-clockwise from +x.

A :class:`Polyline` is a lane centre line with arc length ``s`` along it; a point is described by
its Frenet coordinates ``(s, d)``: ``s`` the arc length of its nearest point on the line, ``d``
the signed lateral offset, positive to the left of the driving direction.

A vehicle box is an oriented rectangle with centre ``(x, y)``, heading ``psi``, length ``L`` and
width ``W``; its corners are ``c + R(psi) (+-L/2, +-W/2)``.  Two boxes overlap iff no separating
axis exists among the four edge normals (separating axis theorem).
"""

from __future__ import annotations

import numpy as np

from nnmpc.kernels import corners, project_many


class Polyline:
    """A piecewise-linear curve through ``points`` (n, 2), n >= 2, with arc-length queries."""

    def __init__(self, points: np.ndarray) -> None:
        pts = np.asarray(points, dtype=float)
        keep = np.r_[True, np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9]
        pts = pts[keep]
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2:
            raise ValueError(f"a polyline needs at least two distinct 2-D points, got {points!r}")
        self.points = pts
        seg = np.diff(pts, axis=0)
        self._seg_len = np.linalg.norm(seg, axis=1)
        self._seg_dir = seg / self._seg_len[:, None]
        self.s_knots = np.r_[0.0, np.cumsum(self._seg_len)]
        self.length = float(self.s_knots[-1])
        self._seg_psi = np.arctan2(self._seg_dir[:, 1], self._seg_dir[:, 0])

    @property
    def arrays(self) -> tuple[np.ndarray, ...]:
        """(points, unit segment directions, segment lengths, knots): what the compiled
        projection (``nnmpc.kernels.project_point``) reads."""
        return (self.points, self._seg_dir, self._seg_len, self.s_knots)

    def project(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Frenet coordinates of points ``xy`` (n, 2) -> ``s`` (n,), ``d`` (n,).

        Points beyond the ends are projected on the extension of the end segments, so ``s`` may
        be negative or exceed ``length``.
        """
        p = np.ascontiguousarray(np.atleast_2d(np.asarray(xy, dtype=float)))
        if not p.flags.writeable:  # the compiled kernel takes writable arrays only (a pandas view)
            p = p.copy()
        return project_many(*self.arrays, p)

    def _segment(self, s: np.ndarray) -> np.ndarray:
        """Index (n,) of the segment holding each arc length ``s`` (n,), the end ones extended."""
        k = np.searchsorted(self.s_knots, s, side="right") - 1
        return np.minimum(np.maximum(k, 0), len(self._seg_len) - 1)

    def point_at(self, s: np.ndarray) -> np.ndarray:
        """Points at arc lengths ``s`` (n,) -> (n, 2); extrapolates linearly past the ends."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        k = self._segment(s)
        return self.points[k] + (s - self.s_knots[k])[:, None] * self._seg_dir[k]

    def heading_at(self, s: np.ndarray) -> np.ndarray:
        """Tangent angle [rad] at arc lengths ``s`` (n,) -> (n,)."""
        return self._seg_psi[self._segment(np.atleast_1d(np.asarray(s, dtype=float)))]

    def resample(self, step: float) -> np.ndarray:
        """Points every ``step`` metres along the line (always including both ends) -> (n, 2)."""
        n = max(2, int(np.ceil(self.length / step)) + 1)
        return self.point_at(np.linspace(0.0, self.length, n))


def norm2(v: np.ndarray) -> np.ndarray:
    """Lengths (...) of 2-vectors ``v`` (..., 2) in float64: ``np.linalg.norm(v, axis=-1)``, the
    same numbers (sqrt(v_x^2 + v_y^2), summed as its reduction sums two terms) without its
    dispatch, a third of its cost on the planner's small arrays."""
    v = np.asarray(v, dtype=float)
    x, y = v[..., 0], v[..., 1]
    return np.sqrt(x * x + y * y)


def wrap_angle(a: np.ndarray | float) -> np.ndarray | float:
    """Angle(s) wrapped into [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def box_corners(x, y, psi, length, width) -> np.ndarray:
    """Corners of oriented boxes; scalar or (n,) inputs -> (n, 4, 2), counter-clockwise.

    Corner (sx l / 2, sy w / 2) of the box's frame, signs (+-), (++), (-+), (--), lies at
    (x + cos(psi) lx - sin(psi) ly, y + sin(psi) lx + cos(psi) ly) [m].
    """
    # writable copies: the kernel's signature takes no read-only views (pandas' columns)
    x, y, psi, length, width = (
        np.array(v, dtype=float, ndmin=1) for v in (x, y, psi, length, width)
    )
    sizes = {len(x), len(y), len(psi), len(length), len(width)} - {1}
    if len(sizes) > 1:
        raise ValueError(f"box_corners: inputs of lengths {sorted(sizes)} do not broadcast")
    return corners(x, y, np.cos(psi), np.sin(psi), length, width)


def boxes_overlap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Whether box ``a`` overlaps each box ``b`` (separating axis test).

    ``a``: corners (4, 2); ``b``: corners (n, 4, 2) -> (n,) bool.  Touching counts as overlap.
    """
    b = np.asarray(b, dtype=float).reshape(-1, 4, 2)
    # Two independent edge directions per rectangle are enough: edges 0-1 and 1-2, whose
    # normals (-e_y, e_x) are the axes (n, 4, 2), a's two then b's two.
    edges_a, edges_b = a[1:3] - a[:2], b[:, 1:3] - b[:, :2]
    axes = np.empty((len(b), 4, 2))
    axes[:, :2, 0], axes[:, :2, 1] = -edges_a[:, 1], edges_a[:, 0]
    axes[:, 2:, 0], axes[:, 2:, 1] = -edges_b[..., 1], edges_b[..., 0]
    proj_a = np.einsum("nak,ck->nac", axes, a)  # (n, 4 axes, 4 corners)
    proj_b = np.einsum("nak,nck->nac", axes, b)
    separated = (proj_a.max(axis=2) < proj_b.min(axis=2)) | (
        proj_b.max(axis=2) < proj_a.min(axis=2)
    )
    return ~separated.any(axis=1)


def boxes_on_road(lanes, lane_width: float, x, y, psi, length, width, margin: float) -> np.ndarray:
    """Whether every corner of each box lies within ``lane_width / 2 + margin`` of some lane.

    ``lanes``: centre lines (Polyline); box arguments scalar or (n,) -> (n,) bool.
    """
    return boxes_off_road(lanes, lane_width, x, y, psi, length, width, margin) <= 0.0


def boxes_off_road(lanes, lane_width: float, x, y, psi, length, width, margin: float) -> np.ndarray:
    """How far [m] each box overhangs the road: the largest over its corners of the distance
    to the nearest lane centre line beyond ``lane_width / 2 + margin`` (0 on the road).

    ``lanes``: centre lines (Polyline); box arguments scalar or (n,) -> (n,) [m].
    """
    corners = box_corners(x, y, psi, length, width).reshape(-1, 2)
    nearest = np.full(len(corners), np.inf)
    for lane in lanes:
        nearest = np.minimum(nearest, np.abs(lane.project(corners)[1]))
    return np.maximum(nearest - (lane_width / 2 + margin), 0.0).reshape(-1, 4).max(axis=1)
