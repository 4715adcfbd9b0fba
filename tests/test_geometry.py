"""Plane geometry: Frenet projection, box overlap, frame conversions."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cosim import frames
from nnmpc.geometry import Polyline, box_corners, boxes_overlap, wrap_angle


def test_projection_of_a_straight_line_is_exact():
    line = Polyline(np.array([[0.0, 0.0], [10.0, 10.0]]))
    s, d = line.project(np.array([[5.0, 5.0], [0.0, 2.0], [20.0, 20.0]]))
    assert s == pytest.approx([math.sqrt(50), math.sqrt(2), math.sqrt(800)])
    assert d == pytest.approx([0.0, math.sqrt(2), 0.0])  # left of the line is positive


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


def _inside(pt, x, y, psi, length, width):
    c, s = math.cos(psi), math.sin(psi)
    dx, dy = pt[0] - x, pt[1] - y
    return abs(c * dx + s * dy) <= length / 2 and abs(-s * dx + c * dy) <= width / 2


@settings(max_examples=300, deadline=None)
@given(pose, pose)
def test_box_overlap_agrees_with_point_sampling(a, b):
    ca = box_corners(*a)[0]
    cb = box_corners(*b)
    got = bool(boxes_overlap(ca, cb)[0])
    # Sample b densely (edges included); any sample inside a proves overlap, and vice versa.
    u = np.linspace(-0.5, 0.5, 41)
    grid = np.array([(i, j) for i in u for j in u])

    def samples(p):
        x, y, psi, length, width = p
        c, s = math.cos(psi), math.sin(psi)
        lx, ly = grid[:, 0] * length, grid[:, 1] * width
        return np.column_stack([x + c * lx - s * ly, y + s * lx + c * ly])

    hit = any(_inside(p, *a) for p in samples(b)) or any(_inside(p, *b) for p in samples(a))
    if hit:
        assert got
    if not got:
        assert not hit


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
