"""Predictors: the next position of every tracked vehicle, given histories and the ego's plan.

The planner calls :meth:`Predictor.predict_next` once per step of its horizon, batched over all
candidates (paper §III-C, Fig. 5: predict, propagate the ego, check, accumulate):

    agents (n_cand, n_agents, t_obs, 2)  observed + already predicted centres, oldest first,
    ego    (n_cand, t_obs, 2)            the ego's past and planned centres,
    ->     (n_cand, n_agents, 2)         every agent's centre one prediction step later.

Histories are spaced by the predictor's ``dt``.  An interactive predictor (the Social-GAN) uses
``ego`` to condition its prediction on the candidate; the constant-velocity one ignores it.
``ego=None``: a scene without an ego, nothing to condition on (``training eval``).

:func:`rollout` is that step-by-step use over a whole horizon, the way the planner iterates:
each step's predictions become the agents' newest history, the ego's planned centre its own.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np


class Predictor(ABC):
    """Base class of every predictor."""

    name: str = "predictor"
    fallbacks: int = 0  # calls answered by a simpler model because the input was unusable

    def __init__(self, dt: float = 0.3, t_obs: int = 8) -> None:
        if not dt > 0:
            raise ValueError(f"predictor dt must be > 0, got {dt!r}")
        if t_obs < 2:
            raise ValueError(f"predictor t_obs must be >= 2, got {t_obs!r}")
        self.dt = dt  # [s] spacing of histories and predictions
        self.t_obs = t_obs  # samples of history the predictor looks at

    @abstractmethod
    def predict_next(
        self, agents: np.ndarray, ego: np.ndarray | None, road_heading: float | None = None
    ) -> np.ndarray:
        """Next centres (n_cand, n_agents, 2); see the module docstring for the shapes.
        ``road_heading`` [rad]: the road's direction, for models that predict in its frame."""


class ConstantVelocityPredictor(Predictor):
    """x_{k+1} = x_k + (x_k - x_{k-m}) / m, the velocity averaged over the last m steps.

    m = ``VELOCITY_WINDOW`` (or fewer when the history is short) smooths sensor noise.
    """

    name = "cv"
    VELOCITY_WINDOW = 2

    def predict_next(
        self, agents: np.ndarray, ego: np.ndarray | None, road_heading: float | None = None
    ) -> np.ndarray:
        m = min(self.VELOCITY_WINDOW, agents.shape[2] - 1)
        vel = (agents[:, :, -1] - agents[:, :, -1 - m]) / m
        return agents[:, :, -1] + vel


def rollout(
    predictor: Predictor,
    agents: np.ndarray,
    ego: np.ndarray | None,
    ego_future: np.ndarray | None = None,
    steps: int | None = None,
    road_heading: float | None = None,
) -> np.ndarray:
    """Predicted centres (n_cand, n_agents, steps, 2) [m] over a horizon, as the planner makes them.

    Step k + 1 is ``predictor.predict_next`` of the histories ending at step k (the last
    ``predictor.t_obs`` centres): the agents' own predictions x_hat_1..k are fed back as their
    newest positions, and the ego's history ends with its planned centres ``ego_future``
    (n_cand, >= steps, 2) up to step k.  ``agents`` (n_cand, n_agents, >= t_obs, 2) and ``ego``
    (n_cand, >= t_obs, 2) are the observed centres, oldest first; ``ego=None``: no ego, nothing
    to condition on.  ``steps`` defaults to the plan's length; ``road_heading`` [rad] goes to
    every call.
    """
    if steps is None:
        if ego_future is None:
            raise ValueError("rollout needs steps, or the ego's planned centres")
        steps = ego_future.shape[1]
    if ego is not None and (ego_future is None or ego_future.shape[1] < steps):
        raise ValueError(f"rollout: the ego's plan must cover the {steps} steps")
    t = predictor.t_obs
    hist = np.array(agents[:, :, -t:], dtype=float)
    ego_hist = None if ego is None else np.array(ego[:, -t:], dtype=float)
    out = []
    for k in range(steps):
        nxt = predictor.predict_next(hist, ego_hist, road_heading)
        out.append(nxt)
        hist = np.concatenate([hist[:, :, 1:], nxt[:, :, None]], axis=2)
        if ego_hist is not None:
            ego_hist = np.concatenate([ego_hist[:, 1:], ego_future[:, k : k + 1]], axis=1)
    return np.stack(out, axis=2)


def resample_history(
    history: np.ndarray, stride: int, t_obs: int, step: np.ndarray | None = None
) -> np.ndarray:
    """Every ``stride``-th row of ``history`` (n, 2) back from the last -> (t_obs, 2), oldest first.

    A history shorter than that (a track just begun, the first steps of a run) is extended back
    from its oldest sample by ``step`` (2,) [m per resampled sample] a sample: the vehicle is
    taken to have driven at its current velocity before it was seen, x_{-k} = x_0 - k step.
    Without ``step``, it is taken to have stood (repeated oldest sample).  Padding a moving car
    as standing made it look as if it had just pulled away: a learnt predictor then forecast it
    nearly standing (a 3 m/s car predicted to move 0.04 m in 2.4 s) and a relative acceleration
    read from it was a large one.
    """
    h = np.asarray(history, dtype=float).reshape(-1, 2)
    picked = h[::-1][::stride][:t_obs][::-1]
    missing = t_obs - len(picked)
    if missing > 0:
        back = np.zeros(2) if step is None else np.asarray(step, dtype=float)
        k = np.arange(missing, 0, -1)[:, None]
        picked = np.vstack([picked[:1] - k * back, picked])
    return picked


def history_step(v: float, psi: float, dt: float) -> np.ndarray:
    """Displacement (2,) [m] in ``dt`` [s] at speed ``v`` [m/s] along heading ``psi`` [rad]: the
    ``step`` of :func:`resample_history` for a vehicle's estimate (0 if not finite)."""
    if not (np.isfinite(v) and np.isfinite(psi)):
        return np.zeros(2)
    return v * dt * np.array([np.cos(psi), np.sin(psi)])
