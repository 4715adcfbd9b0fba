"""Compiled inner loops (numba) of the planner's per-step work.

The planner evaluates a few dozen candidates over 8 steps; as numpy operations on arrays of
that size, each step is dominated by the per-call cost of the operations (about a microsecond
each, some 30 per horizon step), not by arithmetic.  These kernels run the same equations as
scalar loops, compiled once (``cache=True``: to ``__pycache__``, or numba's user cache where the
package is not writable).

Arithmetic: the same operations in the same order as the numpy forms they replaced, so that
sums and products agree bit for bit (the projection is tested against its numpy reference to
the bit); the transcendental functions (tan, arctan, arcsin) come from the C library here and
may differ from numpy's vectorised ones in the last bit.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types

# Explicit signatures: compiled (or loaded from the cache) when this module is imported, with the
# other heavy imports, not inside the first planning step.
F, INT, B = types.float64, types.int64, types.boolean
V, M, T3 = F[:], F[:, :], F[:, :, :]


@njit(types.UniTuple(F, 2)(M, M, V, V, F, F), cache=True)
def project_point(
    points: np.ndarray, seg_dir: np.ndarray, seg_len: np.ndarray, s_knots: np.ndarray,
    px: float, py: float,
) -> tuple[float, float]:  # fmt: skip
    """Frenet ``(s, d)`` of the point (px, py) on the polyline of ``points`` (m + 1, 2) with unit
    segment directions ``seg_dir`` (m, 2), lengths ``seg_len`` (m,) and knots ``s_knots``
    (m + 1,): the nearest foot over all segments (the first of equals), the first and last
    segments extended past the ends (what ``nnmpc.geometry.Polyline.project`` returns)."""
    m = len(seg_len)
    best, s, d = np.inf, 0.0, 0.0
    for j in range(m):
        x0, y0 = points[j, 0], points[j, 1]
        ux, uy = seg_dir[j, 0], seg_dir[j, 1]
        t = (px - x0) * ux + (py - y0) * uy
        if j == m - 1:
            tc = max(t, 0.0)  # past the end
        elif j == 0:
            tc = min(t, seg_len[0])  # before the start
        else:
            tc = min(max(t, 0.0), seg_len[j])
        ox = px - (x0 + tc * ux)
        oy = py - (y0 + tc * uy)
        dist2 = ox * ox + oy * oy
        if dist2 < best:
            best = dist2
            s = s_knots[j] + tc
            d = ux * oy - uy * ox
    return s, d


@njit(types.UniTuple(V, 2)(M, M, V, V, M), cache=True)
def project_many(
    points: np.ndarray, seg_dir: np.ndarray, seg_len: np.ndarray, s_knots: np.ndarray,
    xy: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """:func:`project_point` of every row of ``xy`` (n, 2) -> ``s`` (n,), ``d`` (n,)."""
    n = xy.shape[0]
    s, d = np.empty(n), np.empty(n)
    for i in range(n):
        s[i], d[i] = project_point(points, seg_dir, seg_len, s_knots, xy[i, 0], xy[i, 1])
    return s, d


@njit(F(F, F, F), cache=True)
def _clamp(x: float, lo: float, hi: float) -> float:
    return min(max(x, lo), hi)


@njit(F(INT, F, F, F, F, F, F), cache=True)
def _rule_accel(
    r: int, v: float, a_now: float, dt: float, v_ref: float, accel: float, decel: float
) -> float:
    """The acceleration [m/s^2] speed rule ``r`` asks for at speed ``v`` (every rule but the
    brake, 7, and ``stop``, 3, which needs the lane): ``rollout``'s docstring."""
    if r == 0:  # hold
        return 0.0
    if r == 1:  # slower
        return -min(accel, v / dt)
    if r == 2:  # faster
        return _clamp((v_ref - v) / dt, -decel, accel)
    if r == 4:  # accelerate
        return accel
    if r == 5:  # keep: the applied acceleration, a braking one ending at standstill
        return -min(-a_now, v / dt) if a_now < 0 else a_now
    return -decel  # decelerate


@njit(F(F, F, F, F), cache=True)
def _steer_for(kappa: float, l_f: float, l_r: float, delta_max: float) -> float:
    """The steering [rad] whose steady state holds path curvature ``kappa`` [1/m], bounded."""
    beta = math.asin(_clamp(kappa * l_r, -0.999, 0.999))
    return _clamp(math.atan(math.tan(beta) * (l_f + l_r) / l_r), -delta_max, delta_max)


@njit(types.UniTuple(T3, 2)(V, V, INT, INT[:], M, V, V, B[:], types.Tuple((M, M, V, V)), F, V, V),
      cache=True)  # fmt: skip
def rollout(
    z0: np.ndarray, u0: np.ndarray, n_steps: int, rule: np.ndarray, coef: np.ndarray,
    sf: np.ndarray, k_end: np.ndarray, straight: np.ndarray, line: tuple, s_stop: float,
    plan: np.ndarray, vehicle: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Controls (C, N, 2) and states (C, N + 1, 4) of C candidates from the state ``z0`` (4,)
    (x, y, psi, v) and the applied input ``u0`` (2,) (a, delta): ``CandidateMaker.rollout``.

    Per candidate c: speed rule ``rule[c]`` (a column of ``nnmpc.candidates.RULE_COLUMNS``), spiral
    curvature K(s) = coef[c] . (1, s, s^2, s^3) up to ``sf[c]``, then ``k_end[c]`` (``straight``:
    a straight wheel instead).  ``line``: the source lane's (points, seg_dir, seg_len, s_knots);
    ``s_stop`` [m]: where on it the ``stop`` rule must stand; rule 7 is the emergency brake
    (a_min at jerk_emergency, the wheel straightened).  ``plan`` = (dt, v_ref, accel, decel);
    ``vehicle`` = (l_f, l_r, a_min, a_max, jerk_max, steer_rate_max, delta_max, jerk_emergency).

    Each step: the rule's acceleration, bounded and within jerk_max dt of the last; the
    steering that holds the spiral's curvature at the arc length where the step ends; both
    approached at the actuators' rates (``nnmpc.vehicle.actuate``) and driven as a linear ramp
    from the last input (``nnmpc.vehicle.ramp_step``: one Euler step with the ramp's mean).
    """
    dt, v_ref, accel, decel = plan[0], plan[1], plan[2], plan[3]
    l_f, l_r, a_min, a_max = vehicle[0], vehicle[1], vehicle[2], vehicle[3]
    jerk_max, rate_max, delta_max, jerk_emergency = vehicle[4], vehicle[5], vehicle[6], vehicle[7]
    points, seg_dir, seg_len, s_knots = line
    n_c = len(rule)
    z = np.empty((n_c, n_steps + 1, 4))
    u = np.empty((n_c, n_steps, 2))
    a_now = u0[0]
    ratio = l_r / (l_f + l_r)
    half = dt / (2.0 * dt)  # the ramp's mean over a whole step
    for c in range(n_c):
        x, y, psi, v = z0[0], z0[1], z0[2], z0[3]
        z[c, 0, 0], z[c, 0, 1], z[c, 0, 2], z[c, 0, 3] = x, y, psi, v
        a_last, d_last = u0[0], u0[1]
        arc = 0.0
        r = rule[c]
        jerk = jerk_emergency if r == 7 else jerk_max
        for k in range(n_steps):
            if r == 7:  # the brake: straight to a_min, at the emergency rate
                a = a_min
            elif r == 3:  # stop: v_ref, but able to stand at s_stop
                room = s_stop - project_point(points, seg_dir, seg_len, s_knots, x, y)[0]
                v_cap = math.sqrt(2 * decel * max(room, 0.0))
                a = _clamp((min(v_ref, v_cap) - v) / dt, -decel, accel)
            else:
                a = _rule_accel(r, v, a_now, dt, v_ref, accel, decel)
            if r != 7:
                a = _clamp(a, a_min, a_max)
                a = _clamp(a, a_last - jerk_max * dt, a_last + jerk_max * dt)
            v_next = max(v + 0.5 * (a_last + a) * dt, 0.0)
            end = arc + 0.5 * (v + v_next) * dt
            if straight[c] or r == 7:
                delta = 0.0
            else:
                kappa = k_end[c]
                if end < sf[c]:
                    kappa = coef[c, 0] + end * (coef[c, 1] + end * (coef[c, 2] + end * coef[c, 3]))
                delta = _steer_for(kappa, l_f, l_r, delta_max)
            # the applied input after dt, at the actuators' rates
            a_k = a_last + _clamp(a - a_last, -jerk * dt, jerk * dt)
            d_k = d_last + _clamp(delta - d_last, -rate_max * dt, rate_max * dt)
            u[c, k, 0], u[c, k, 1] = a_k, d_k
            # one Euler step with the ramp's mean input
            a_m = a_last + (a_k - a_last) * half
            d_m = d_last + (d_k - d_last) * half
            beta = math.atan(ratio * math.tan(d_m))
            x = x + dt * v * math.cos(psi + beta)
            y = y + dt * v * math.sin(psi + beta)
            psi = psi + dt * v / l_r * math.sin(beta)
            v = max(v + dt * a_m, 0.0)
            z[c, k + 1, 0], z[c, k + 1, 1], z[c, k + 1, 2], z[c, k + 1, 3] = x, y, psi, v
            a_last, d_last = a_k, d_k
            arc = end
    return u, z


CORNER_DEFICIT = math.sqrt(2.0) - 1.0  # a corner's distance outside the circles, per unit of w


@njit(types.UniTuple(M, 2)(M, V, F, F, T3, M, V, V, B), cache=True)
def circle_gaps(
    ego_xy: np.ndarray, ego_psi: np.ndarray, ego_hl: float, ego_hw: float, xy: np.ndarray,
    psi: np.ndarray, hl: np.ndarray, hw: np.ndarray, boxes: bool,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """``nnmpc.safety.three_circle_distance`` for ego poses ``ego_xy`` (M, 2), ``ego_psi`` (M,)
    against vehicles ``xy`` (M, A, 2), ``psi`` (M, A) of half sizes ``hl``, ``hw`` (A,) ->
    (g (M, A) [m], phi (M, A) [rad]); see there for the equations (``boxes`` False: the
    paper's circle distance alone)."""
    n_m, n_a = psi.shape
    g = np.empty((n_m, n_a))
    phi = np.empty((n_m, n_a))
    ex, ey = np.empty(3), np.empty(3)
    ox, oy = np.empty(3), np.empty(3)
    for m in range(n_m):
        ce, se = math.cos(ego_psi[m]), math.sin(ego_psi[m])
        for p in range(3):
            off = (ego_hl - ego_hw) * (p - 1.0)
            ex[p] = ego_xy[m, 0] + off * ce
            ey[p] = ego_xy[m, 1] + off * se
        for a in range(n_a):
            co, so = math.cos(psi[m, a]), math.sin(psi[m, a])
            for q in range(3):
                off = (hl[a] - hw[a]) * (q - 1.0)
                ox[q] = xy[m, a, 0] + off * co
                oy[q] = xy[m, a, 1] + off * so
            best, rmx, rmy = np.inf, 0.0, 0.0
            for p in range(3):  # the nearest pair of circles (the first of equals)
                for q in range(3):
                    rx, ry = ex[p] - ox[q], ey[p] - oy[q]
                    d2 = rx * rx + ry * ry
                    if d2 < best:
                        best, rmx, rmy = d2, rx, ry
            phi_circ = math.atan2(rmy, rmx) - psi[m, a]
            if not boxes:
                g[m, a], phi[m, a] = math.sqrt(best) - (ego_hw + hw[a]), phi_circ
                continue
            g_circ = math.sqrt(best) - (ego_hw + hw[a]) * (1 + CORNER_DEFICIT)
            # projections on the four edge normals (separating axes): t_e, n_e, t_o, n_o
            dx, dy = xy[m, a, 0] - ego_xy[m, 0], xy[m, a, 1] - ego_xy[m, 1]
            cos_rel = abs(ce * co + se * so)
            sin_rel = abs(ce * so - se * co)
            gap = abs(ce * dx + se * dy) - ego_hl - hl[a] * cos_rel - hw[a] * sin_rel
            axis_phi = ego_psi[m] - psi[m, a]
            other = abs(-se * dx + ce * dy) - ego_hw - hl[a] * sin_rel - hw[a] * cos_rel
            if other > gap:
                gap, axis_phi = other, ego_psi[m] - psi[m, a] + np.pi / 2
            other = abs(co * dx + so * dy) - hl[a] - ego_hl * cos_rel - ego_hw * sin_rel
            if other > gap:
                gap, axis_phi = other, 0.0
            other = abs(-so * dx + co * dy) - hw[a] - ego_hl * sin_rel - ego_hw * cos_rel
            if other > gap:
                gap, axis_phi = other, np.pi / 2
            phi[m, a] = axis_phi if gap >= g_circ else phi_circ
            g[m, a] = max(g_circ, gap)
    return g, phi


@njit(T3(V, V, V, V, V, V), cache=True)
def corners(
    x: np.ndarray, y: np.ndarray, c: np.ndarray, s: np.ndarray, length: np.ndarray,
    width: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """``nnmpc.geometry.box_corners`` from centres ``x``, ``y``, heading cosines ``c`` and sines
    ``s``, ``length`` and ``width`` (each (n,) or (1,), broadcast) -> (n, 4, 2): the corners
    (+l, -w), (+l, +w), (-l, +w), (-l, -w) at x + c lx - s ly, y + s lx + c ly."""
    n = max(len(x), len(y), len(c), len(s), len(length), len(width))
    out = np.empty((n, 4, 2))
    signs = ((1.0, -1.0), (1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0))
    for i in range(n):
        xi, yi = x[min(i, len(x) - 1)], y[min(i, len(y) - 1)]
        ci, si = c[min(i, len(c) - 1)], s[min(i, len(s) - 1)]
        hl, hw = length[min(i, len(length) - 1)] / 2.0, width[min(i, len(width) - 1)] / 2.0
        for j in range(4):
            lx, ly = signs[j][0] * hl, signs[j][1] * hw
            out[i, j, 0] = xi + ci * lx - si * ly
            out[i, j, 1] = yi + si * lx + ci * ly
    return out
