"""Safety measures of the NNMPC (paper §III-C and §III-D, SPEC §6.4-6.5).

Three-circle distance.  A vehicle with centre c, heading psi, half length h and half width w is
covered by three circles of radius w centred at c + q (h - w) (cos psi, sin psi), q in {-1, 0, 1}.
Between the ego and vehicle i,

    g_i = min_{p, q} |c_p - c_i,q| - (w + w_i),

a lower bound of the distance between the two rectangles (each rectangle lies inside its
circles), exact for aligned vehicles one behind the other (then g_i is the bumper gap).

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


def circle_centres(xy: np.ndarray, psi: np.ndarray, half_length, half_width) -> np.ndarray:
    """Circle centres of vehicles: ``xy`` (..., 2), ``psi`` (...) -> (..., 3, 2)."""
    off = (np.asarray(half_length) - np.asarray(half_width))[..., None] * np.array([-1.0, 0.0, 1.0])
    direction = np.stack([np.cos(psi), np.sin(psi)], axis=-1)  # (..., 2)
    return xy[..., None, :] + off[..., :, None] * direction[..., None, :]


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
    ego_c = circle_centres(ego_xy, ego_psi, ego_hl, ego_hw)  # (C, 3, 2)
    oth_c = circle_centres(xy, psi, np.broadcast_to(hl, psi.shape), np.broadcast_to(hw, psi.shape))
    rel = ego_c[:, None, :, None, :] - oth_c[:, :, None, :, :]  # (C, A, 3 ego, 3 other, 2)
    dist = np.linalg.norm(rel, axis=-1).reshape(*psi.shape, 9)
    k = np.argmin(dist, axis=-1)
    g = np.take_along_axis(dist, k[..., None], axis=-1)[..., 0] - (ego_hw + hw)
    rel_min = np.take_along_axis(rel.reshape(*psi.shape, 9, 2), k[..., None, None], axis=-2)[
        ..., 0, :
    ]
    phi = np.arctan2(rel_min[..., 1], rel_min[..., 0]) - psi
    return g, phi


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
