"""Plane geometry: Frenet projection, box overlap, frame conversions."""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from nnmpc.geometry import Polyline, box_corners, boxes_overlap, norm2, wrap_angle
from sumo_scenarios import frames


def test_projection_of_a_straight_line_is_exact():
    line = Polyline(np.array([[0.0, 0.0], [10.0, 10.0]]))
    s, d = line.project(np.array([[5.0, 5.0], [0.0, 2.0], [20.0, 20.0]]))
    assert s == pytest.approx([math.sqrt(50), math.sqrt(2), math.sqrt(800)])
    assert d == pytest.approx([0.0, math.sqrt(2), 0.0])  # left of the line is positive


def _numpy_project(line: Polyline, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The vectorised numpy projection the compiled kernel replaced (the reference)."""
    pts, seg = line.points, np.diff(line.points, axis=0)
    seg_len = np.linalg.norm(seg, axis=1)
    ux, uy = (seg / seg_len[:, None]).T
    px, py = p[:, :1], p[:, 1:2]
    x0, y0 = pts[:-1, 0], pts[:-1, 1]
    t = (px - x0) * ux + (py - y0) * uy
    tc = np.minimum(np.maximum(t, 0.0), seg_len)
    tc[:, 0] = np.minimum(t[:, 0], seg_len[0])
    tc[:, -1] = np.maximum(t[:, -1], 0.0)
    ox, oy = px - (x0 + tc * ux), py - (y0 + tc * uy)
    k = np.argmin(ox * ox + oy * oy, axis=1)
    i = np.arange(len(p))
    return line.s_knots[k] + tc[i, k], ux[k] * oy[i, k] - uy[k] * ox[i, k]


def test_box_corners_are_the_rotated_half_sizes_to_the_bit():
    """The compiled corners against the numpy formula they replaced, broadcast scalars too."""
    rng = np.random.default_rng(1)
    x, y, psi, length, width = (rng.normal(size=9) * k for k in (80.0, 80.0, 3.0, 5.0, 2.0))
    for args in ((x, y, psi, length, width), (x, y, psi, 4.5, 1.8), (x[0], y[0], psi[0], 4.5, 1.8)):
        xb, yb, pb, lb, wb = np.broadcast_arrays(*(np.atleast_1d(v) for v in args))
        c, s = np.cos(pb)[:, None], np.sin(pb)[:, None]
        lx = np.array([1.0, 1.0, -1.0, -1.0]) * (lb / 2.0)[:, None]
        ly = np.array([-1.0, 1.0, 1.0, -1.0]) * (wb / 2.0)[:, None]
        ref = np.stack([xb[:, None] + c * lx - s * ly, yb[:, None] + s * lx + c * ly], axis=2)
        np.testing.assert_array_equal(box_corners(*args), ref)
    frozen = x.copy()
    frozen.flags.writeable = False  # a pandas column, say
    np.testing.assert_array_equal(
        box_corners(frozen, y, psi, 4.5, 1.8), box_corners(x, y, psi, 4.5, 1.8)
    )
    with pytest.raises(ValueError, match="do not broadcast"):
        box_corners(x, y[:3], psi, 4.5, 1.8)


@pytest.mark.parametrize("n_points", [2, 3, 40])
def test_the_compiled_projection_is_the_numpy_one_to_the_bit(n_points):
    rng = np.random.default_rng(n_points)
    line = Polyline(np.cumsum(rng.normal([3.0, 0.0], 1.0, (n_points, 2)), axis=0))
    p = rng.uniform(-20, 3 * n_points + 20, (500, 2))
    s, d = line.project(p)
    s_ref, d_ref = _numpy_project(line, p)
    assert np.array_equal(s, s_ref) and np.array_equal(d, d_ref)


def test_projection_round_trips_on_an_arc():
    phi = np.linspace(0, math.pi / 2, 200)
    line = Polyline(np.column_stack([50 * np.sin(phi), 50 * (1 - np.cos(phi))]))
    s_true = np.array([5.0, 30.0, 60.0])
    pts = line.point_at(s_true)
    psi = line.heading_at(s_true)
    off = pts + 1.2 * np.column_stack([-np.sin(psi), np.cos(psi)])
    s, d = line.project(off)
    assert s == pytest.approx(s_true, abs=0.05)
    assert d == pytest.approx([1.2] * 3, abs=0.01)


pose = st.tuples(
    st.floats(-10, 10), st.floats(-10, 10), st.floats(-math.pi, math.pi),
    st.floats(1.0, 6.0), st.floats(0.5, 3.0),
)  # fmt: skip


def _segments_cross(p1, p2, q1, q2) -> bool:
    def orient(a, b, c):
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])

    d1, d2 = orient(q1, q2, p1), orient(q1, q2, p2)
    d3, d4 = orient(p1, p2, q1), orient(p1, p2, q2)
    if d1 == d2 == d3 == d4 == 0:  # collinear: do the extents meet?
        return all(
            max(min(p1[k], p2[k]), min(q1[k], q2[k])) <= min(max(p1[k], p2[k]), max(q1[k], q2[k]))
            for k in (0, 1)
        )
    return d1 * d2 <= 0 and d3 * d4 <= 0


def _contains(poly, pt) -> bool:  # convex, counter-clockwise
    return all(
        (poly[(k + 1) % 4][0] - poly[k][0]) * (pt[1] - poly[k][1])
        - (poly[(k + 1) % 4][1] - poly[k][1]) * (pt[0] - poly[k][0])
        >= 0
        for k in range(4)
    )


def _overlap_reference(a, b) -> bool:
    """Exact and independent of the SAT: an edge crossing, or one box inside the other."""
    edges = any(
        _segments_cross(a[i], a[(i + 1) % 4], b[j], b[(j + 1) % 4])
        for i in range(4)
        for j in range(4)
    )
    return edges or _contains(a, b[0]) or _contains(b, a[0])


@settings(max_examples=400, deadline=None)
@given(pose, pose)
def test_box_overlap_agrees_with_an_exact_reference(a, b):
    def resized(pose, by):
        return box_corners(*pose[:3], pose[3] + by, pose[4] + by)[0]

    # Boxes that touch to within rounding (a corner on an edge, at headings like pi whose sine
    # is 1e-16) are ambiguous to any exact test: only clear cases count.
    assume(_overlap_reference(resized(a, -1e-9), resized(b, -1e-9))
           == _overlap_reference(resized(a, 1e-9), resized(b, 1e-9)))  # fmt: skip
    ca = box_corners(*a)[0]
    cb = box_corners(*b)
    assert bool(boxes_overlap(ca, cb)[0]) == _overlap_reference(ca, cb[0])


def test_box_overlap_known_cases():
    ego = box_corners(0.0, 0.0, 0.0, 4.0, 1.8)[0]
    others = box_corners(
        np.array([4.1, 3.9, 0.0, 0.0, 3.5]), np.array([0.0, 0.0, 1.85, 1.75, 3.0]),
        np.array([0.0, 0.0, 0.0, 0.0, math.pi / 4]), 4.0, 1.8,
    )  # fmt: skip
    assert boxes_overlap(ego, others).tolist() == [False, True, False, True, False]


def test_frames_round_trip_and_conventions():
    # North in SUMO (0 deg) is +y, i.e. heading pi/2; east (90 deg) is +x, heading 0.
    assert frames.nav_deg_to_heading(0.0) == pytest.approx(math.pi / 2)
    assert frames.nav_deg_to_heading(90.0) == pytest.approx(0.0)
    assert frames.heading_to_nav_deg(-math.pi / 2) == pytest.approx(180.0)
    for psi in np.linspace(-3, 3, 13):
        assert wrap_angle(
            frames.nav_deg_to_heading(frames.heading_to_nav_deg(psi)) - psi
        ) == pytest.approx(0, abs=1e-9)
    fx, fy = frames.centre_to_front(1.0, 2.0, math.pi / 2, 4.0)
    assert (fx, fy) == pytest.approx((1.0, 4.0))
    cx, cy = frames.front_to_centre(np.array(fx), np.array(fy), math.pi / 2, 4.0)
    assert (float(cx), float(cy)) == pytest.approx((1.0, 2.0))


def test_norm2_is_numpys_norm_to_the_bit():
    rng = np.random.default_rng(12)
    for shape in [(2,), (7, 2), (18, 12, 2)]:
        for scale in (1e-3, 1.0, 1e3):
            v = rng.normal(0.0, scale, shape)
            np.testing.assert_array_equal(norm2(v), np.linalg.norm(v, axis=-1))
