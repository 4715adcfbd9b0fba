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

from nnmpc import kernels


def three_circle_distance(
    ego_xy: np.ndarray,
    ego_psi: np.ndarray,
    ego_hl: float,
    ego_hw: float,
    xy: np.ndarray,
    psi: np.ndarray,
    hl: np.ndarray,
    hw: np.ndarray,
    boxes: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """g_i and the direction phi (in vehicle i's frame) for every candidate and vehicle.

    ``ego_xy`` (C, 2), ``ego_psi`` (C,); ``xy`` (C, A, 2), ``psi`` (C, A); ``hl``, ``hw`` (A,)
    half sizes of the vehicles -> (g (C, A) [m], phi (C, A) [rad]).  ``boxes``: g as in the
    module docstring (the corner deficit and the edge normals); False: the paper's g_circ alone,
    phi then always the direction between the nearest circles.
    """
    psi = np.asarray(psi, dtype=float)
    n_c, n_a = psi.shape

    def f8(a, shape: tuple[int, ...]) -> np.ndarray:  # what the compiled kernel takes
        if (
            type(a) is np.ndarray and a.shape == shape and a.dtype == np.float64
            and a.flags.c_contiguous and a.flags.writeable
        ):  # fmt: skip
            return a  # as it is (np.require's own checks cost more than the kernel's work)
        return np.require(np.broadcast_to(a, shape), float, ["C", "W"])

    return kernels.circle_gaps(
        f8(ego_xy, (n_c, 2)), f8(ego_psi, (n_c,)), float(ego_hl), float(ego_hw),
        f8(xy, (n_c, n_a, 2)), f8(psi, (n_c, n_a)), f8(hl, (n_a,)), f8(hw, (n_a,)), boxes,
    )  # fmt: skip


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
