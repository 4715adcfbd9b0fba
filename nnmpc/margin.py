"""The adaptive margin: the safety buffers widened by the real-time prediction error.

Each planning step the predictions made one step (``dt``) earlier are compared with the
vehicles' estimates now; per vehicle the last ``ade_window`` errors are kept, split along and
across its heading.  The margin is

    eps_lng = eps_lng_0 + min(e_lng, ade_cap),   eps_lat = eps_lat_0 + min(e_lat, ade_cap),

with e the largest over the vehicles of the mean |error| over the window [m].
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from nnmpc.interface import AgentEstimate
from nnmpc.params import NNMPCParams


def _mean_abs(values: list[float]) -> float:
    """The mean of |v| over ``values``, as ``np.abs(values).mean()`` computes it (the same
    number): up to 7 terms summed in order, 8 as numpy's pairwise tree; more through numpy.
    A few microseconds instead of numpy's 15 for the adaptive margin's windows of 8."""
    n = len(values)
    if n > 8:
        return float(np.abs(np.asarray(values, dtype=float)).mean())
    x = [abs(v) for v in values]
    if n == 8:
        total = ((x[0] + x[1]) + (x[2] + x[3])) + ((x[4] + x[5]) + (x[6] + x[7]))
    else:  # in order; not sum(), which compensates its rounding from Python 3.12 on
        total = 0.0
        for v in x:
            total += v
    return total / n


class AdaptiveMargin:
    """The one-step prediction errors of the last ``params.ade_window`` steps, and the margin."""

    def __init__(self, params: NNMPCParams) -> None:
        self.params = params
        self.errors: dict[str, deque] = {}
        self.error = (0.0, 0.0)  # [m] along / across: what the margin adds (before the cap)
        self._pending: list[tuple[float, dict[str, np.ndarray]]] = []
        self._margin: tuple[float, float] | None = None  # since the last update

    def expect(self, t: float, predicted: dict[str, np.ndarray]) -> None:
        """Where the vehicles ``predicted`` (id -> centre (2,) [m]) should be at time ``t``."""
        self._pending.append((t, predicted))

    def update(self, t: float, agents: tuple[AgentEstimate, ...]) -> None:
        """Compare the predictions due by ``t`` with the vehicles' current estimates."""
        now = {a.agent_id: a for a in agents}
        keep = []
        for t_target, preds in self._pending:
            if t_target > t + 1e-6:
                keep.append((t_target, preds))
                continue
            for vid, xy in preds.items():
                a = now.get(vid)
                if a is None:
                    continue
                err = a.xy - xy
                c, s = math.cos(a.psi), math.sin(a.psi)
                self.errors.setdefault(vid, deque(maxlen=self.params.ade_window)).append(
                    (c * err[0] + s * err[1], -s * err[0] + c * err[1])
                )
        self._pending = keep
        for vid in [v for v in self.errors if v not in now]:
            del self.errors[vid]
        self._margin = None

    def margin(self) -> tuple[float, float]:
        """(eps_lng, eps_lat) [m]: the default buffers plus the largest recent errors."""
        if self._margin is not None:
            return self._margin
        p = self.params
        e_lng = e_lat = 0.0
        for errs in self.errors.values():
            if errs:
                e_lng = max(e_lng, _mean_abs([float(e[0]) for e in errs]))
                e_lat = max(e_lat, _mean_abs([float(e[1]) for e in errs]))
        self.error = (e_lng, e_lat)
        self._margin = (p.eps_lng + min(e_lng, p.ade_cap), p.eps_lat + min(e_lat, p.ade_cap))
        return self._margin
