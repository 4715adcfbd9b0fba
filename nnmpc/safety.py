"""Safety measures of the NNMPC (paper §III-C and §III-D).

Three-circle distance.  A vehicle with centre c, heading psi, half length h and half width w is
modelled by three circles of radius w centred at c + q (h - w) (cos psi, sin psi), q in {-1, 0, 1}
(the paper's Eq. 14).  Between the ego and vehicle i the paper's measure is

    g_circ = min_{p, q} |c_p - c_i,q| - (w + w_i),

exact for aligned vehicles one behind the other (then it is the bumper gap).  The circles do not
cover the rectangle's corners, though: a corner lies w (sqrt 2 - 1) (0.37 m for w = 0.9) outside
them, so g_circ can exceed the true gap, for example for vehicles side by side and offset.  We use

    g_i = max( g_circ - (w + w_i)(sqrt 2 - 1),  max_a gap_a ),

both terms lower bounds of the rectangle distance: the first subtracts the corner deficit; the
second is the largest separation of the rectangles' projections on the four edge normals a,
gap_a = |a . (c_i - c)| - (h |a . t| + w |a . n|) - (h_i |a . t_i| + w_i |a . n_i|), exact for
vehicles in line and for vehicles side by side.  So g_i never overestimates the gap, and it is
the bumper gap for vehicles in line.

Adaptive, direction-dependent margin.  With phi the direction from vehicle i's nearest circle to
the ego's nearest circle, measured in vehicle i's frame, the constraint is

    g_i >= (eps0_lng + e_lng) |cos phi| + (eps0_lat + e_lat) |sin phi|,

where eps0 is the default buffer and (e_lng, e_lat) the largest real-time prediction errors
(ADE over the last steps, across vehicles) along and across the vehicles' headings.  This is how
we read the paper's split of the ADE buffer into longitudinal and lateral parts: a vehicle in the
next lane is not held to the longitudinal buffer sideways.

Terminal set.  In the road frame at the dead end p_e (t: the road direction theta, n: the normal
towards the target lane), with xi = (p - p_e) . t and eta = (p - p_e) . n, a terminal position is
feasible when

    eta >= min(slope * (xi + setback), eta_max),

the half-plane bounded by the line of slope ``slope`` (the paper: delta_max) through the point
``setback`` metres before the dead end, capped at ``eta_max`` (the lane boundary: a terminal
point in the target lane is always feasible, however far past the dead end).  A terminal point
in the source lane must stay behind that line; past it only a position displaced towards the
target lane is admitted, so the ego never plans itself into a spot it cannot steer out of (the
freezing problem, paper §III-D1).
"""

from __future__ import annotations

import numpy as np

CORNER_DEFICIT = np.sqrt(2.0) - 1.0  # a corner's distance outside the circles, per unit of w


def three_circle_distance(
    ego_xy: np.ndarray,
    ego_psi: np.ndarray,
    ego_hl: float,
    ego_hw: float,
    xy: np.ndarray,
    psi: np.ndarray,
    hl: np.ndarray,
    hw: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """g_i and the direction phi (in vehicle i's frame) for every candidate and vehicle.

    ``ego_xy`` (C, 2), ``ego_psi`` (C,); ``xy`` (C, A, 2), ``psi`` (C, A); ``hl``, ``hw`` (A,)
    half sizes of the vehicles -> (g (C, A) [m], phi (C, A) [rad]).
    """
    q = np.array([-1.0, 0.0, 1.0])
    ce, se = np.cos(ego_psi)[:, None], np.sin(ego_psi)[:, None]  # (C, 1)
    co, so = np.cos(psi), np.sin(psi)  # (C, A)
    # Circle centres: ego (C, 3), others (C, A, 3), x and y apart (cheaper than stacking).
    off_e = (ego_hl - ego_hw) * q
    ex = ego_xy[:, 0:1] + off_e * ce
    ey = ego_xy[:, 1:2] + off_e * se
    off_o = (np.asarray(hl) - np.asarray(hw))[..., None] * q  # (A, 3) or (C, A, 3)
    ox = xy[..., 0:1] + off_o * co[..., None]
    oy = xy[..., 1:2] + off_o * so[..., None]
    rx = ex[:, None, :, None] - ox[:, :, None, :]  # (C, A, 3 ego, 3 other)
    ry = ey[:, None, :, None] - oy[:, :, None, :]
    d2 = (rx * rx + ry * ry).reshape(*psi.shape, 9)
    k = np.argmin(d2, axis=-1)[..., None]
    g_circ = np.sqrt(np.take_along_axis(d2, k, axis=-1)[..., 0]) - (ego_hw + hw) * (
        1 + CORNER_DEFICIT
    )
    rmx = np.take_along_axis(rx.reshape(*psi.shape, 9), k, axis=-1)[..., 0]
    rmy = np.take_along_axis(ry.reshape(*psi.shape, 9), k, axis=-1)[..., 0]
    phi = np.arctan2(rmy, rmx) - psi
    # Projections on the four edge normals (separating axes): (t_e, n_e, t_o, n_o).
    dx = xy[..., 0] - ego_xy[:, 0:1]
    dy = xy[..., 1] - ego_xy[:, 1:2]
    ce, se = np.broadcast_to(ce, psi.shape), np.broadcast_to(se, psi.shape)
    cos_rel = np.abs(ce * co + se * so)  # |t_e . t_o| = |n_e . n_o|
    sin_rel = np.abs(ce * so - se * co)  # |t_e . n_o| = |n_e . t_o|
    gaps = (
        np.abs(ce * dx + se * dy) - ego_hl - hl * cos_rel - hw * sin_rel,  # along t_e
        np.abs(-se * dx + ce * dy) - ego_hw - hl * sin_rel - hw * cos_rel,  # along n_e
        np.abs(co * dx + so * dy) - hl - ego_hl * cos_rel - ego_hw * sin_rel,  # along t_o
        np.abs(-so * dx + co * dy) - hw - ego_hl * sin_rel - ego_hw * cos_rel,  # along n_o
    )
    stacked = np.stack(gaps)
    best = np.argmax(stacked, axis=0)
    gap_sat = np.take_along_axis(stacked, best[None], axis=0)[0]
    # Direction of the separation in vehicle i's frame: that of the separating axis when it
    # gives the bound, else that of the nearest circles.
    rel_psi = ego_psi[:, None] - psi
    axis_phi = np.choose(
        best, [rel_psi, rel_psi + np.pi / 2, np.zeros_like(psi), np.full_like(psi, np.pi / 2)]
    )
    phi = np.where(gap_sat >= g_circ, axis_phi, phi)
    return np.maximum(g_circ, gap_sat), phi


def safety_margin(phi: np.ndarray, eps_lng: float, eps_lat: float) -> np.ndarray:
    """Required distance in direction ``phi``: eps_lng |cos phi| + eps_lat |sin phi|."""
    return eps_lng * np.abs(np.cos(phi)) + eps_lat * np.abs(np.sin(phi))


def terminal_feasible(
    xy: np.ndarray,
    dead_end: np.ndarray,
    theta: float,
    side: float,
    slope: float,
    setback: float,
    eta_max: float = np.inf,
) -> np.ndarray:
    """Whether positions ``xy`` (n, 2) lie in the terminal set (see the module docstring).

    ``theta`` [rad]: the road's direction at the dead end; ``side``: +1 when the target lane is
    to the left of the source lane, -1 when to the right.
    """
    rel = np.atleast_2d(xy) - np.asarray(dead_end)
    t = np.array([np.cos(theta), np.sin(theta)])
    n = side * np.array([-np.sin(theta), np.cos(theta)])
    return rel @ n >= np.minimum(slope * (rel @ t + setback), eta_max)
