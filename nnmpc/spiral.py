"""Cubic polynomial spirals (Kelly & Nagy 2003; paper §III-A).

Curvature cubic in arc length s in [0, s_f], given by its values p = (p0, p1, p2, p3) at
s = 0, s_f/3, 2 s_f/3, s_f:

    K(s) = a0 + a1 s + a2 s^2 + a3 s^3,
    a0 = p0,
    a1 = -(11 p0 - 18 p1 + 9 p2 - 2 p3) / (2 s_f),
    a2 = 9 (2 p0 - 5 p1 + 4 p2 - p3) / (2 s_f^2),
    a3 = -9 (p0 - 3 p1 + 3 p2 - p3) / (2 s_f^3).

Heading psi(s) = a0 s + a1 s^2/2 + a2 s^3/3 + a3 s^4/4 (closed form), position
x(s) = int cos psi, y(s) = int sin psi by Simpson's rule over ``N_SIMPSON`` intervals, all in the
start pose's frame (start at the origin, heading 0).  Bending energy

    f_be = int_0^s_f K(s)^2 ds = sum_ij a_i a_j s_f^(i+j+1) / (i + j + 1).

Problem: given the start curvature p0, the end curvature p3 and the end pose (x_f, y_f, psi_f),

    min_{p1, p2, s_f}  f_be + w_x (x(s_f) - x_f)^2 + w_y (y(s_f) - y_f)^2
                            + w_psi (psi(s_f) - psi_f)^2
    s.t.  |p1| <= K_max, |p2| <= K_max   (the paper's bounds)
          |K(s_j)| <= K_max at ``N_CURV_CHECK`` points along the path (CasADi solver only).

:class:`CasadiSpiralSolver` builds this NLP once and solves it per call with parameters and a
warm start (SQP with the ``qrqp`` QP solver); :class:`ScipySpiralSolver` is the paper's L-BFGS-B
on the same objective (numerical gradients, box bounds only), the reference for tests and
``cosim bench``.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.optimize import minimize

from nnmpc.compiled import compiled

N_SIMPSON = 16  # Simpson intervals for x(s_f), y(s_f) (even)
N_CURV_CHECK = 12  # interior points where |K| <= K_max is enforced
END_WEIGHT = 1e4  # weight of the soft end conditions (x, y in m^2, psi in rad^2)
END_TOLERANCE = 0.02  # [m, rad] a solution whose end misses by more counts as failed
# SQP reports "search direction too small" when it has converged to within machine precision.
CONVERGED = ("Solve_Succeeded", "Search_Direction_Becomes_Too_Small")
NEWTON_STEPS = 4  # Newton steps of a warm start (``CasadiSpiralSolver.solve_many``)
NEWTON_TOLERANCE = 1e-7  # largest last Newton step (p1, p2 [1/m], s_f [m]) of a kept result
BOUND_ROOM = 1e-6  # [1/m] a kept Newton result keeps this far inside the curvature bounds
SAMPLE_NODES = 1601  # nodes of the fine integration used to sample a solved spiral
SF_RANGE = (0.9, 3.0)  # s_f bounds as multiples of the straight-line distance to the end


@dataclass(frozen=True)
class SpiralSolution:
    """A solved spiral: knots ``p`` (4,), length ``sf`` [m], solver status and timing."""

    p: np.ndarray
    sf: float
    success: bool
    status: str
    solve_ms: float
    cost: float

    def coefficients(self) -> np.ndarray:
        return spiral_coefficients(self.p, self.sf)

    def curvature(self, s: float) -> float:
        """K(s) [1/m] (closed form)."""
        return float(_curvature(spiral_coefficients(self.p, self.sf), s))

    def sample(self, s: np.ndarray) -> np.ndarray:
        """Poses and curvature at arc lengths ``s`` (n,) -> (n, 4) [x, y, psi, K] (start frame).

        Positions come from a fine trapezoidal integration (error below 1e-4 m for s_f <= 60 m).
        """
        return sample_spiral(self.p, self.sf, s)

    def end_error(self, end: np.ndarray) -> tuple[float, float]:
        """(position error [m], heading error [rad]) of the true end pose against ``end`` (3,)."""
        pose = self.sample(np.array([self.sf]))[0]
        return float(np.hypot(pose[0] - end[0], pose[1] - end[1])), float(abs(pose[2] - end[2]))


def spiral_coefficients(p, sf):
    """Cubic coefficients (a0..a3) of K(s) from knots ``p`` (4,) and length ``sf``.

    Works on numbers and on CasADi symbols alike.
    """
    p0, p1, p2, p3 = p[0], p[1], p[2], p[3]
    return (
        p0,
        -(11 * p0 - 18 * p1 + 9 * p2 - 2 * p3) / (2 * sf),
        9 * (2 * p0 - 5 * p1 + 4 * p2 - p3) / (2 * sf**2),
        -9 * (p0 - 3 * p1 + 3 * p2 - p3) / (2 * sf**3),
    )


def _heading(a, s):
    return a[0] * s + a[1] * s**2 / 2 + a[2] * s**3 / 3 + a[3] * s**4 / 4


def _curvature(a, s):
    return a[0] + a[1] * s + a[2] * s**2 + a[3] * s**3


def _bending_energy(a, sf):
    return sum(a[i] * a[j] * sf ** (i + j + 1) / (i + j + 1) for i in range(4) for j in range(4))


def _simpson_end(a, sf, cos, sin):
    """(x(sf), y(sf)) by Simpson's rule; ``cos``/``sin`` from numpy or CasADi."""
    h = sf / N_SIMPSON
    x = y = 0
    for k in range(N_SIMPSON + 1):
        w = 1 if k in (0, N_SIMPSON) else (4 if k % 2 else 2)
        psi = _heading(a, k * h)
        x = x + w * cos(psi)
        y = y + w * sin(psi)
    return x * h / 3, y * h / 3


def end_residual(w: np.ndarray, p0: float, p3: float, end: np.ndarray) -> float:
    """Largest miss of the end conditions (Simpson positions [m], heading [rad]); inf if NaN."""
    if not np.all(np.isfinite(w)):
        return float("inf")
    a = spiral_coefficients((p0, w[0], w[1], p3), w[2])
    x, y = _simpson_end(a, w[2], np.cos, np.sin)
    return float(max(abs(x - end[0]), abs(y - end[1]), abs(_heading(a, w[2]) - end[2])))


def objective_numpy(w: np.ndarray, p0: float, p3: float, end: np.ndarray) -> float:
    """The spiral objective at decision ``w`` = (p1, p2, sf) for end pose ``end`` (3,)."""
    a = spiral_coefficients((p0, w[0], w[1], p3), w[2])
    x, y = _simpson_end(a, w[2], np.cos, np.sin)
    psi = _heading(a, w[2])
    return float(
        _bending_energy(a, w[2])
        + END_WEIGHT * ((x - end[0]) ** 2 + (y - end[1]) ** 2 + (psi - end[2]) ** 2)
    )


def sample_spiral(p: np.ndarray, sf: float, s: np.ndarray) -> np.ndarray:
    """(n, 4) [x, y, psi, K] at arc lengths ``s`` (clamped to [0, sf]) of spiral (p, sf)."""
    a = spiral_coefficients(p, sf)
    s = np.clip(np.atleast_1d(np.asarray(s, dtype=float)), 0.0, sf)
    grid = np.linspace(0.0, sf, SAMPLE_NODES)
    psi_g = _heading(a, grid)
    h = grid[1] - grid[0]
    cx, cy = np.cos(psi_g), np.sin(psi_g)
    xs = np.concatenate([[0.0], np.cumsum((cx[:-1] + cx[1:]) * h / 2)])
    ys = np.concatenate([[0.0], np.cumsum((cy[:-1] + cy[1:]) * h / 2)])
    return np.column_stack(
        [np.interp(s, grid, xs), np.interp(s, grid, ys), _heading(a, s), _curvature(a, s)]
    )


def initial_guess(
    end: np.ndarray, p0: float = 0.0, p3: float = 0.0, k_max: float = 1.0
) -> np.ndarray:
    """A start for (p1, p2, sf) from the small-angle model of the spiral.

    With s_f fixed at the chord length, psi(s_f) and y(s_f) ~ int psi are linear in (p1, p2);
    the 2x2 system psi(s_f) = psi_f, y(s_f) = y_f gives knots that start the solver inside the
    right basin (an S-curve for a lane change), clipped to the curvature bound.
    """
    sf = max(float(np.hypot(end[0], end[1])), 0.5) * 1.02

    def lin(p1: float, p2: float) -> np.ndarray:
        a = spiral_coefficients((p0, p1, p2, p3), sf)
        psi = sum(a[i] * sf ** (i + 1) / (i + 1) for i in range(4))
        y = sum(a[i] * sf ** (i + 2) / ((i + 1) * (i + 2)) for i in range(4))
        return np.array([psi, y])

    base = lin(0.0, 0.0)
    jac = np.column_stack([lin(1.0, 0.0) - base, lin(0.0, 1.0) - base])
    knots = np.linalg.solve(jac, np.array([end[2], end[1]]) - base)
    return np.r_[np.clip(knots, -k_max, k_max), sf]


def sf_bounds(end: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) bounds of s_f for end poses ``end`` (..., 3): SF_RANGE times the chord."""
    end = np.asarray(end, dtype=float)
    chord = np.maximum(np.hypot(end[..., 0], end[..., 1]), 0.5)
    return SF_RANGE[0] * chord, SF_RANGE[1] * chord


def start_point(end, p0, p3, k_max, warm) -> tuple[np.ndarray, float, float]:
    """(start (p1, p2, sf), sf lower bound, sf upper bound) shared by both solvers."""
    lo, hi = sf_bounds(end)
    x0 = initial_guess(end, p0, p3, k_max) if warm is None else np.asarray(warm, float).copy()
    x0[2] = np.clip(x0[2], lo, hi)
    return x0, lo, hi


def newton_steps(f: ca.SX, x: ca.SX, par: ca.SX, steps: int) -> tuple[ca.SX, ca.SX, ca.SX]:
    """``steps`` Newton steps x <- x - H(x)^-1 grad f(x) on the objective ``f`` of the decision
    ``x`` (parameters ``par``), unrolled into expressions of the starting x: (the last iterate,
    the one before it, the Hessian H as an expression of x).  Cheap warm starts for problems
    solved again and again from a nearby solution; the caller checks the result."""
    hess, grad = ca.hessian(f, x)
    delta = grad / hess if x.numel() == 1 else ca.solve(hess, grad)
    step = ca.Function("newton_step", [x, par], [x - delta])
    prev = x
    for _ in range(steps - 1):
        prev = step(prev, par)
    return step(prev, par), prev, hess


def quiet_sqp_options(max_iter: int, **extra) -> dict:
    """CasADi ``sqpmethod`` options: qrqp, silent, failures reported as a status not raised."""
    return {
        "qpsol": "qrqp",
        "print_header": False,
        "print_iteration": False,
        "print_time": False,
        "print_status": False,
        "error_on_fail": False,
        "max_iter": max_iter,
        "qpsol_options": {
            "print_iter": False, "print_header": False, "print_info": False, "error_on_fail": False,
        },
        **extra,
    }  # fmt: skip


class CasadiSpiralSolver:
    """The spiral NLP, built once; :meth:`solve` per call with parameters and a warm start."""

    def __init__(self, k_max: float) -> None:
        if not k_max > 0:
            raise ValueError(f"k_max must be > 0, got {k_max!r}")
        self.k_max = k_max
        w = ca.SX.sym("w", 3)  # p1, p2, sf
        par = ca.SX.sym("par", 5)  # x_f, y_f, psi_f, p0, p3
        a = spiral_coefficients((par[3], w[0], w[1], par[4]), w[2])
        x, y = _simpson_end(a, w[2], ca.cos, ca.sin)
        psi = _heading(a, w[2])
        f = _bending_energy(a, w[2]) + END_WEIGHT * (
            (x - par[0]) ** 2 + (y - par[1]) ** 2 + (psi - par[2]) ** 2
        )
        checks = [_curvature(a, w[2] * j / (N_CURV_CHECK + 1)) for j in range(1, N_CURV_CHECK + 1)]
        g = ca.vertcat(*checks)
        self._objective = ca.Function("spiral_objective", [w, par], [f])
        self._gradient = ca.Function("spiral_gradient", [w, par], [ca.gradient(f, w)])
        opts = quiet_sqp_options(60, tol_du=1e-7, tol_pr=1e-7)
        self._solver = ca.nlpsol("spiral", "sqpmethod", {"x": w, "p": par, "f": f, "g": g}, opts)
        self._lbg = np.full(N_CURV_CHECK, -k_max)
        self._ubg = np.full(N_CURV_CHECK, k_max)
        # Warm starts: NEWTON_STEPS Newton steps on the objective, w <- w - H(w)^-1 grad f(w),
        # as one CasADi function; mapped over all spirals of a planning step (``solve_many``).
        # It also returns what decides whether the result stands: the last step, the objective
        # before and after, the end's miss (as ``end_residual``) and the largest |curvature|.
        last, wk, _ = newton_steps(f, w, par, NEWTON_STEPS)
        miss = ca.fmax(ca.fmax(ca.fabs(x - par[0]), ca.fabs(y - par[1])), ca.fabs(psi - par[2]))
        k_abs = ca.fmax(ca.mmax(ca.fabs(g)), ca.fmax(ca.fabs(w[0]), ca.fabs(w[1])))
        after = ca.Function("spiral_checks", [w, par], [f, miss, k_abs])(last, par)
        # cse: the unrolled steps repeat subexpressions; merging them evaluates each once (the
        # same operations on the same values: the same numbers, 15 % fewer instructions).
        # Compiled where a C compiler is at hand (``nnmpc.compiled``: the same numbers, about
        # 4x faster than CasADi's virtual machine).
        self._newton = compiled(
            ca.Function(
                "spiral_newton_steps",
                [w, par],
                [last, ca.norm_inf(last - wk), f, *after],
                {"cse": True},
            )
        )
        self._newton_maps: dict[int, ca.Function] = {}

    def objective(self, w: np.ndarray, p0: float, p3: float, end: np.ndarray) -> float:
        return float(self._objective(w, np.r_[end, p0, p3]))

    def gradient(self, w: np.ndarray, p0: float, p3: float, end: np.ndarray) -> np.ndarray:
        """Exact gradient of the objective with respect to (p1, p2, sf) (3,)."""
        return np.asarray(self._gradient(w, np.r_[end, p0, p3])).ravel()

    def solve(
        self, end: np.ndarray, p0: float = 0.0, p3: float = 0.0, warm: np.ndarray | None = None
    ) -> SpiralSolution:
        """Spiral from the origin (heading 0, curvature ``p0``) to ``end`` = (x_f, y_f, psi_f)."""
        end = np.asarray(end, dtype=float)
        x0, lo, hi = start_point(end, p0, p3, self.k_max, warm)
        t0 = time.perf_counter()
        res = self._solver(
            x0=x0,
            p=np.r_[end, p0, p3],
            lbx=[-self.k_max, -self.k_max, lo],
            ubx=[self.k_max, self.k_max, hi],
            lbg=self._lbg,
            ubg=self._ubg,
        )
        ms = (time.perf_counter() - t0) * 1e3
        stats = self._solver.stats()
        w = np.asarray(res["x"]).ravel()
        status = str(stats.get("return_status", ""))
        ok = status in CONVERGED and end_residual(w, p0, p3, end) < END_TOLERANCE
        p = np.array([p0, w[0], w[1], p3])
        return SpiralSolution(p, float(w[2]), ok, status, ms, float(res["f"]))

    def solve_many(
        self,
        ends: np.ndarray,
        p0: np.ndarray,
        p3: np.ndarray,
        warms: list[np.ndarray | None],
    ) -> list[SpiralSolution]:
        """``solve`` for n spirals: ends (n, 3), p0 (n,), p3 (n,), warm starts (n entries).

        The warm-started ones first take ``NEWTON_STEPS`` Newton steps together, in one call:
        planning steps 0.1 s apart move the end condition by centimetres, and from the last
        step's solution Newton converges quadratically.  A result is kept when its last step is
        below ``NEWTON_TOLERANCE`` (so it is the stationary point the SQP would converge to),
        the objective did not increase, every bound and curvature check holds with room (an
        inactive constraint: the unconstrained optimum is the constrained one) and the end is
        met; any other spiral, and every cold start, is solved by the SQP (``solve``).
        """
        n = len(ends)
        out: list[SpiralSolution | None] = [None] * n
        warm = [k for k in range(n) if warms[k] is not None]
        if warm:
            t0 = time.perf_counter()
            m = len(warm)
            end = np.asarray(ends, dtype=float)[warm]
            x0 = np.array([warms[k] for k in warm], dtype=float)
            lo, hi = sf_bounds(end)
            x0[:, 2] = np.clip(x0[:, 2], lo, hi)  # as ``start_point``
            par = np.column_stack([end, np.asarray(p0)[warm], np.asarray(p3)[warm]])
            fmap = self._newton_maps.get(m)
            if fmap is None:
                fmap = self._newton_maps[m] = self._newton.map(m)
            w, last, f_old, f_new, miss, k_abs = (
                np.asarray(r).reshape(-1, m) for r in fmap(x0.T, par.T)
            )
            ok = (
                np.isfinite(w).all(axis=0)
                & (last[0] < NEWTON_TOLERANCE)
                & (f_new[0] <= f_old[0] + 1e-9)
                & (lo <= w[2])
                & (w[2] <= hi)
                & (k_abs[0] < self.k_max - BOUND_ROOM)
                & (miss[0] < END_TOLERANCE)
            )
            ms = (time.perf_counter() - t0) * 1e3 / m
            for j in np.flatnonzero(ok):
                k = warm[j]
                p = np.array([p0[k], w[0, j], w[1, j], p3[k]])
                out[k] = SpiralSolution(p, float(w[2, j]), True, "Newton", ms, float(f_new[0, j]))
        for k in range(n):
            if out[k] is None:
                out[k] = self.solve(ends[k], p0[k], p3[k], warms[k])
        return out


@functools.cache
def spiral_solver(k_max: float) -> CasadiSpiralSolver:
    """The :class:`CasadiSpiralSolver` of ``k_max``, built once per process: it holds no state
    between calls but its functions, and building them (about 0.1 s) was most of the cost of
    making a planner, once per run of a batch."""
    return CasadiSpiralSolver(k_max)


class ScipySpiralSolver:
    """The paper's solver: L-BFGS-B with numerical gradients and box bounds on (p1, p2, sf)."""

    def __init__(self, k_max: float) -> None:
        self.k_max = k_max

    def solve(
        self, end: np.ndarray, p0: float = 0.0, p3: float = 0.0, warm: np.ndarray | None = None
    ) -> SpiralSolution:
        end = np.asarray(end, dtype=float)
        x0, lo, hi = start_point(end, p0, p3, self.k_max, warm)
        t0 = time.perf_counter()
        res = minimize(
            objective_numpy,
            x0,
            args=(p0, p3, end),
            method="L-BFGS-B",
            bounds=[(-self.k_max, self.k_max), (-self.k_max, self.k_max), (lo, hi)],
            options={"maxiter": 500, "ftol": 1e-12, "gtol": 1e-9},
        )
        ms = (time.perf_counter() - t0) * 1e3
        p = np.array([p0, res.x[0], res.x[1], p3])
        ok = bool(res.success) and end_residual(res.x, p0, p3, end) < END_TOLERANCE
        return SpiralSolution(p, float(res.x[2]), ok, str(res.message), ms, float(res.fun))
