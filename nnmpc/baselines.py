"""The decision rules of the paper's two baselines (paper §IV-D) on the NNMPC's candidates:
``game-tree-rule`` and ``probabilistic-rule``, an ablation of the NNMPC's choice.  The methods
as their own sources describe them are :mod:`nnmpc.literature` (``game-tree``,
``probabilistic``).

Both interact with one target-lane vehicle at a time, re-chosen every planning step, and share
the NNMPC's candidates (spiral lane changes, nudges, keep-lane, accelerate, decelerate), its
safety checks and its trackers, so that only the decision differs.

The interacting vehicle (:func:`interacting_vehicle`) is the *follower of the gap* the ego
would enter now: the target-lane vehicle whose front is nearest behind the ego's front, within
``interaction_range``.  When that driver is judged not to yield, the next gap back is tried: the
follower behind it becomes the interacting vehicle (``skip`` below).

**Game tree** (after Isele et al. 2019, ITSC, arXiv 1909.12914).  One level of ego intentions
against the interacting driver's two intentions, a matrix game:

- responses: *yield* (the driver brakes at ``yield_decel`` to a stop) or *not yield* (it keeps
  its speed); every other vehicle keeps its speed;
- every ego candidate is rolled out and checked against each response; its value is the
  belief-weighted cost E[J] = b J_yield + (1 - b) J_not, plus ``lambda_risk`` (1 - b) when it is
  safe only if the driver yields; a candidate unsafe under *yield*, or whose risk 1 - b exceeds
  ``risk_max`` when unsafe under *not yield*, is discarded;
- belief b = P(cooperative) per driver, prior ``prior``, updated by Bayes' rule from the driver's
  observed acceleration whenever the ego signals (its body within ``signal_band`` of the lane
  boundary): a cooperative driver's acceleration ~ N(``mu_yield``, ``sigma``), an aggressive
  driver's ~ N(``mu_not``, ``sigma``); each update first relaxes b towards the prior by
  ``forget`` so that a driver's type can be re-learnt.  A driver whose belief falls below
  ``skip_below`` is skipped for the next gap.

**Probabilistic** (after Wei et al. 2013, IV).  The interacting driver's acceleration relative
to the ego's, a_rel = a_i - a_ego (averaged over ``accel_window``), is projected onto a fixed
Gaussian of yielding behaviour: P(yield) = 1 - Phi((a_rel - mu) / sigma).  A driver standing
behind the ego (speed below ``standing_speed``) is taken to yield.  Decision rule:

- P(yield) >= ``merge_above``, or the gap behind the ego already open (``min_gap`` +
  ``time_gap`` x the driver's speed), or the ego's centre already across the boundary: merge
  (lane-change candidates only);
- P(yield) < ``wait_below`` for ``give_up_after`` seconds: give up this gap, let the driver pass
  (keep lane, decelerate) and try the next one;
- otherwise: wait in the lane, edging towards the boundary (nudge candidates) so that the driver
  notices.

Where the papers are silent, the values here are our choices; docs/design.md lists them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from nnmpc.evaluation import Candidate, Evaluation
from nnmpc.geometry import norm2
from nnmpc.interface import AgentEstimate, PlannerInput
from nnmpc.literature.probabilistic import p_yield
from nnmpc.literature.scene import observed_accel
from nnmpc.merge_first import least_cost
from nnmpc.nnmpc import NNMPCParams, NNMPCPlanner
from nnmpc.prediction import ConstantVelocityPredictor
from nnmpc.vehicle import BicycleParams


@dataclass(frozen=True)
class InteractionParams:
    interaction_range: float = 25.0  # [m] behind the ego's front
    accel_window: int = 3  # prediction steps (0.3 s each) over which accelerations are taken

    def __post_init__(self) -> None:
        if not self.interaction_range > 0:
            raise ValueError(f"interaction_range must be > 0, got {self.interaction_range!r}")
        if self.accel_window < 1:
            raise ValueError(f"accel_window must be >= 1, got {self.accel_window!r}")


def target_lane_followers(
    inp: PlannerInput, agents: list[AgentEstimate], rng: float
) -> list[AgentEstimate]:
    """Target-lane vehicles with their front behind the ego's front (within ``rng``), nearest
    first."""
    tgt = inp.road.target_line
    half_w = inp.road.lane_width / 2
    s_ego, _ = tgt.project(inp.ego.xy[None])
    ego_front = float(s_ego[0]) + inp.ego.length / 2
    out = []
    for a in agents:
        s, d = tgt.project(a.xy[None])
        if abs(float(d[0])) >= half_w:
            continue
        gap = ego_front - (float(s[0]) + a.length / 2)
        if 0.0 <= gap <= rng:
            out.append((gap, a))
    return [a for _, a in sorted(out, key=lambda g: g[0])]


class ResponsePredictor(ConstantVelocityPredictor):
    """Constant velocity for all, except agent ``focus`` under ``mode`` "yield": it brakes at
    ``decel`` along its direction of motion until it stands."""

    name = "response"

    def __init__(self, dt: float, decel: float) -> None:
        super().__init__(dt=dt)
        self.decel = decel
        self.focus: int | None = None
        self.mode = "not-yield"

    def predict_next(
        self, agents: np.ndarray, ego: np.ndarray, road_heading: float | None = None
    ) -> np.ndarray:
        out = super().predict_next(agents, ego)
        if self.focus is not None and self.mode == "yield":
            k = self.focus
            last = agents[:, k, -1]
            step = agents[:, k, -1] - agents[:, k, -2]
            dist = norm2(step)[..., None]
            new = np.maximum(dist - self.decel * self.dt**2, 0.0)
            out[:, k] = last + np.where(dist > 1e-9, step / np.maximum(dist, 1e-9) * new, 0.0)
        return out


def _signalling(inp: PlannerInput, band: float) -> bool:
    """Whether the ego's body is within ``band`` of the boundary to the target lane (or past)."""
    _, d = inp.road.source_line.project(inp.ego.xy[None])
    side = 1.0 if inp.road.target > inp.road.source else -1.0
    edge = side * float(d[0]) + inp.ego.width / 2
    return edge >= inp.road.lane_width / 2 - band


@dataclass(frozen=True)
class GameTreeParams:
    prior: float = 0.5  # P(cooperative) of a driver never observed
    mu_yield: float = -1.0  # [m/s^2] a cooperative driver's acceleration while the ego signals
    mu_not: float = 0.2  # [m/s^2] an aggressive driver's
    sigma: float = 0.8  # [m/s^2]
    forget: float = 0.05  # per update, the share of the prior mixed back in
    yield_decel: float = 2.0  # [m/s^2] the *yield* response
    risk_max: float = 0.2  # largest accepted P(not yield) for a candidate unsafe without a yield
    lambda_risk: float = 2e4  # cost per unit of that risk
    skip_below: float = 0.2  # a driver believed cooperative less than this is skipped
    signal_band: float = 0.6  # [m] ego edge this near the boundary counts as signalling

    def __post_init__(self) -> None:
        for name in ("prior", "forget", "risk_max", "skip_below"):
            value = getattr(self, name)
            if not 0 <= value <= 1:
                raise ValueError(f"GameTreeParams.{name} must be in [0, 1], got {value!r}")
        for name in ("sigma", "yield_decel"):
            if not getattr(self, name) > 0:
                raise ValueError(f"GameTreeParams.{name} must be > 0, got {getattr(self, name)!r}")
        if self.lambda_risk < 0 or self.signal_band < 0:
            raise ValueError("GameTreeParams.lambda_risk and signal_band must be >= 0")


def _own_choice(params: NNMPCParams | None) -> NNMPCParams:
    """The NNMPC's parameters without its own choice rule (``merge_first``): a baseline decides
    by its own, on the same candidates."""
    return replace(params or NNMPCParams(), merge_first=False)


class GameTreeRulePlanner(NNMPCPlanner):
    """Ego intentions x the interacting driver's yield / not yield, belief-weighted (docstring)."""

    name = "game-tree-rule"

    def __init__(
        self,
        params: NNMPCParams | None = None,
        game: GameTreeParams | None = None,
        interaction: InteractionParams | None = None,
        vehicle: BicycleParams | None = None,
    ) -> None:
        params = _own_choice(params)
        self.game = game or GameTreeParams()
        self.interaction = interaction or InteractionParams()
        self.response = ResponsePredictor(params.dt, self.game.yield_decel)
        super().__init__(params, self.response, vehicle)
        self.belief: dict[str, float] = {}
        self._last_update = -math.inf

    def update_beliefs(self, inp: PlannerInput, agents: list[AgentEstimate]) -> None:
        """Bayes' rule on every signalled follower's observed acceleration (once per dt)."""
        g = self.game
        if inp.t - self._last_update < self.params.dt - 1e-9 or not _signalling(inp, g.signal_band):
            return
        self._last_update = inp.t
        for a in target_lane_followers(inp, agents, self.interaction.interaction_range):
            acc = observed_accel(a, inp.history_dt, self.params.dt, self.interaction.accel_window)
            b = self.belief.get(a.agent_id, g.prior)
            b = (1 - g.forget) * b + g.forget * g.prior
            like_y = math.exp(-0.5 * ((acc - g.mu_yield) / g.sigma) ** 2)
            like_n = math.exp(-0.5 * ((acc - g.mu_not) / g.sigma) ** 2)
            self.belief[a.agent_id] = b * like_y / max(b * like_y + (1 - b) * like_n, 1e-12)

    def select(
        self, inp: PlannerInput, cands: list[Candidate], agents: list[AgentEstimate], diag: dict
    ) -> tuple[int | None, Evaluation]:
        g = self.game
        self.update_beliefs(inp, agents)
        followers = target_lane_followers(inp, agents, self.interaction.interaction_range)
        target = None
        for a in followers:  # the nearest gap whose follower is not known to be aggressive
            target = a
            if self.belief.get(a.agent_id, g.prior) >= g.skip_below:
                break
        if target is None:
            self.response.focus = None
            ev = self.evaluate(inp, cands, agents)
            diag.update(interacting="", belief=float("nan"))
            return least_cost(ev.cost, ev.feasible), ev
        k = next(i for i, a in enumerate(agents) if a.agent_id == target.agent_id)
        b = self.belief.get(target.agent_id, g.prior)
        self.response.focus = k
        self.response.mode = "yield"
        ev_y = self.evaluate(inp, cands, agents)
        self.response.mode = "not-yield"
        ev_n = self.evaluate(inp, cands, agents)
        self.response.focus = None
        risk = 1.0 - b
        only_if_yield = ev_y.feasible & ~ev_n.feasible
        feasible = ev_y.feasible & (ev_n.feasible | (risk <= g.risk_max))
        cost = b * ev_y.cost + (1 - b) * np.where(ev_n.feasible, ev_n.cost, ev_y.cost)
        cost = cost + g.lambda_risk * risk * only_if_yield
        reason = [
            r_y or (f"risk:{risk:.2f}" if (not f_n and risk > g.risk_max) else "")
            for r_y, f_n in zip(ev_y.reason, ev_n.feasible, strict=True)
        ]
        ev = Evaluation(
            cost, feasible, reason, np.minimum(ev_y.min_slack, ev_n.min_slack),
            ev_n.predictions, min(ev_y.start_slack, ev_n.start_slack), ev_n.brake_predictions,
        )  # fmt: skip
        diag.update(interacting=target.agent_id, belief=b)
        return least_cost(ev.cost, ev.feasible), ev


@dataclass(frozen=True)
class ProbabilisticParams:
    mu: float = -0.5  # [m/s^2] centre of the Gaussian of yielding (relative acceleration)
    sigma: float = 0.5  # [m/s^2]
    merge_above: float = 0.7  # P(yield) from which the ego merges
    wait_below: float = 0.3  # P(yield) below which the gap is given up after ``give_up_after``
    give_up_after: float = 2.0  # [s]
    standing_speed: float = 0.5  # [m/s] a driver slower than this behind the ego yields
    # A gap already open needs no yield: the ego's rear this far ahead of the driver's front,
    # min_gap + time_gap * v_driver [m], is accepted as it is.
    min_gap: float = 2.0  # [m]
    time_gap: float = 1.0  # [s]

    def __post_init__(self) -> None:
        if (
            not self.sigma > 0
            or min(self.give_up_after, self.standing_speed, self.min_gap, self.time_gap) < 0
        ):
            raise ValueError(
                "ProbabilisticParams: need sigma > 0 and give_up_after, standing_speed, "
                "min_gap, time_gap >= 0"
            )
        if not 0 <= self.wait_below <= self.merge_above <= 1:
            raise ValueError(
                "ProbabilisticParams: need 0 <= wait_below <= merge_above <= 1, got "
                f"{self.wait_below!r}, {self.merge_above!r}"
            )


class ProbabilisticRulePlanner(NNMPCPlanner):
    """Merge when the interacting driver is likely yielding, else wait or try the next gap."""

    name = "probabilistic-rule"

    def __init__(
        self,
        params: NNMPCParams | None = None,
        prob: ProbabilisticParams | None = None,
        interaction: InteractionParams | None = None,
        vehicle: BicycleParams | None = None,
    ) -> None:
        params = _own_choice(params)
        super().__init__(params, ConstantVelocityPredictor(dt=params.dt), vehicle)
        self.prob = prob or ProbabilisticParams()
        self.interaction = interaction or InteractionParams()
        self.skipped: set[str] = set()
        self._low_since: dict[str, float] = {}

    def yield_probability(self, inp: PlannerInput, agent: AgentEstimate) -> float:
        pr, w = self.prob, self.interaction.accel_window
        if agent.v < pr.standing_speed:
            return 1.0
        a_rel = observed_accel(agent, inp.history_dt, self.params.dt, w) - observed_accel(
            inp.ego, inp.history_dt, self.params.dt, w
        )
        return p_yield(a_rel, pr.mu, pr.sigma)

    def select(
        self, inp: PlannerInput, cands: list[Candidate], agents: list[AgentEstimate], diag: dict
    ) -> tuple[int | None, Evaluation]:
        pr = self.prob
        ev = self.evaluate(inp, cands, agents)
        followers = target_lane_followers(inp, agents, self.interaction.interaction_range)
        followers = [a for a in followers if a.agent_id not in self.skipped]
        intention = np.array([c.intention for c in cands])
        if not followers:
            decision, p = "merge", 1.0
        else:
            target = followers[0]
            p = self.yield_probability(inp, target)
            tgt = inp.road.target_line
            s_e, d_e = tgt.project(inp.ego.xy[None])
            s_f, _ = tgt.project(target.xy[None])
            gap = (s_e[0] - inp.ego.length / 2) - (s_f[0] + target.length / 2)
            open_gap = gap >= pr.min_gap + pr.time_gap * target.v
            committed = abs(float(d_e[0])) < inp.road.lane_width / 2  # centre across already
            if p >= pr.merge_above or open_gap or committed:
                decision = "merge"
                self._low_since.pop(target.agent_id, None)
            elif p < pr.wait_below:
                since = self._low_since.setdefault(target.agent_id, inp.t)
                decision = "next-gap" if inp.t - since >= pr.give_up_after else "wait"
                if decision == "next-gap":
                    self.skipped.add(target.agent_id)
            else:
                decision = "wait"
                self._low_since.pop(target.agent_id, None)
            diag["interacting"] = target.agent_id
        allowed = {
            "merge": ("target",),
            "wait": ("nudge", "source", "decelerate"),
            "next-gap": ("source", "decelerate"),
        }[decision]
        mask = ev.feasible & np.isin(intention, allowed)
        if not mask.any() and decision == "merge":  # no safe merge yet: wait
            mask = ev.feasible & np.isin(intention, ("nudge", "source", "decelerate"))
        diag.update(p_yield=p, decision=decision)
        ev = replace(ev, feasible=mask)
        return least_cost(ev.cost, ev.feasible), ev
