"""Cooperativeness of background drivers: the paper's yield zones over SUMO.

Merging vehicles are the ego and every vehicle whose centre is in the source (closed) lane; they
merge into the target lane, whose drivers this layer governs.  For a driver ``i`` in the target
lane and a merging vehicle ``m``, with the merger's body projected on the target lane's centre
line as the intervals [s_min, s_max] x [d_min, d_max] and the driver's front at s_i:

- ``m`` is *ahead* when s_max > s_i and s_min - s_i < ``yield_range``;
- zone A (forced yield): the body intersects the driver's own path, d_max > -r and d_min < r
  with r = w_i/2 + ``zone_a_clearance`` (``sim.zone_a = "path"``, the default: the paper's
  vehicle that "intersects with the path of the vehicle"), so that a body entering the lane
  less deeply leaves the driver room to pass and is zone B; or, with ``"lane"``, the whole lane
  corridor, r = W/2;
- zone B (selective yield): not in A, and the body's nearest edge lies within
  ``zone_b_base + eta_p_i`` of the lane boundary.

An encounter (i, m) starts when ``m`` enters zone A or B of ``i``; one Bernoulli draw with
probability eta_c_i decides whether ``i`` yields in zone B.  Zone A always forces the yield.  It
ends once ``m`` has been in neither zone for ``encounter_release`` seconds, or has cut in (its
centre in the target lane: SUMO's car following then sees it as a leader).  A yielding driver
follows ``m`` as a virtual leader at the speed SUMO's own car-following model gives for that gap
(``vehicle.getFollowSpeed``); the command is released (``setSpeed(-1)``) as soon as the driver
yields to nobody.  SUMO ignores a vehicle only partly across the lane boundary, which is why zone
A has to live here.

With the lane corridor, a driver stops for good beside an ego whose front corner has crossed
the boundary by a few centimetres ahead of the driver's front: the ego can neither cut in (the
driver beside it) nor advance (the broken car): the "level standoff" behind most failures of
every planner in the first Table I study.  The ``"path"`` rule, now the default, removes it,
and also takes away the forced stop that a nudge 0.2 m across the boundary bought.
"""

from __future__ import annotations

from dataclasses import dataclass

import libsumo
import numpy as np

from cosim.config import SimConfig
from cosim.traffic import RoadGeometry, TrafficState
from nnmpc.geometry import box_corners

SPEED_MODE_DEFAULT = 31  # SUMO: all safety checks on
SPEED_MODE_YIELD = 27  # safe speed kept, but braking beyond the comfortable decel allowed
EMERGENCY_DECEL = 9.0  # [m/s^2]


@dataclass
class Encounter:
    driver: str
    merger: str
    t_start: float
    zone_start: str  # "A" or "B"
    yields: bool  # the Bernoulli draw (zone A yields regardless)
    last_seen: float
    t_end: float | None = None
    forced: bool = False  # zone A was entered during the encounter


@dataclass(frozen=True)
class DriverTraits:
    eta_c: float  # cooperativeness, probability of yielding in zone B
    eta_p: float  # [m] vertical perception range, widens (> 0) or narrows zone B
    min_gap: float  # [m] SUMO minGap, subtracted from gaps handed to getFollowSpeed


class CooperationLayer:
    """Applies zone A / zone B yielding to the target lane's drivers every step."""

    def __init__(
        self,
        road: RoadGeometry,
        source: int,
        target: int,
        config: SimConfig,
        rng: np.random.Generator,
    ) -> None:
        self.road = road
        self.source = source
        self.target = target
        self.config = config
        self.rng = rng
        self.traits: dict[str, DriverTraits] = {}
        self.encounters: list[Encounter] = []  # every encounter, in order of start
        self._open: dict[tuple[str, str], Encounter] = {}
        self._commanded: set[str] = set()
        self._eta_p_max = 0.0  # [m] the widest zone B any driver has had (a bound, never lowered)

    def register(self, vehicle_id: str, eta_c: float, eta_p: float, min_gap: float) -> None:
        """Make ``vehicle_id`` a driver governed by the layer."""
        self.traits[vehicle_id] = DriverTraits(eta_c, eta_p, min_gap)
        self._eta_p_max = max(self._eta_p_max, eta_p)

    def forget(self, vehicle_id: str) -> None:
        """The vehicle left the simulation."""
        self.traits.pop(vehicle_id, None)
        self._commanded.discard(vehicle_id)
        for key in [k for k in self._open if vehicle_id in k]:
            self._close(key, None)

    def mergers(self, state: TrafficState, ego_id: str, exclude: set[str]) -> list[int]:
        """Indices of merging vehicles: the ego and vehicles centred in the source lane."""
        candidates = np.flatnonzero(state.lane == self.source).tolist()
        if ego_id in state.ids:
            candidates.append(state.index(ego_id))
        return sorted(i for i in set(candidates) if state.ids[i] not in exclude)

    def apply(self, state: TrafficState, merger_idx: list[int]) -> None:
        """Decide encounters from the true ``state`` and command the yielding drivers."""
        cfg = self.config
        lane = self.road.lanes[self.target]
        half_w = self.road.lane_width / 2.0
        drivers = [
            i
            for i, vid in enumerate(state.ids)
            if vid in self.traits and state.lane[i] == self.target
        ]
        active: dict[tuple[str, str], tuple[str, float, float]] = {}
        if not drivers:
            merger_idx = []
        # A body whose nearest edge is farther from the target lane than any zone reaches
        # (its lateral extent (l/2)|sin theta| + (w/2)|cos theta| about its centre's d) cannot
        # be in one: most mergers drive centred in the source lane and are skipped here.
        widest = float(state.width[drivers].max()) / 2.0 if drivers else 0.0
        reach_max = half_w if cfg.zone_a == "lane" else widest + cfg.zone_a_clearance
        beyond = half_w + max(cfg.zone_b_base + self._eta_p_max, reach_max - half_w)
        m_all = np.asarray(merger_idx, dtype=int)
        m_all = m_all[state.lane[m_all] != self.target]  # cut in: SUMO sees it now
        theta = state.psi[m_all] - lane.heading_at(state.s[m_all, self.target])
        extent = state.length[m_all] / 2.0 * np.abs(np.sin(theta)) + state.width[
            m_all
        ] / 2.0 * np.abs(np.cos(theta))
        for m in m_all[np.abs(state.d[m_all, self.target]) - extent <= beyond].tolist():
            corners = box_corners(
                state.xy[m, 0], state.xy[m, 1], state.psi[m], state.length[m], state.width[m]
            )[0]
            s_c, d_c = lane.project(corners)
            s_min, s_max, d_min, d_max = s_c.min(), s_c.max(), d_c.min(), d_c.max()
            outside = d_min - half_w if state.d[m, self.target] > 0 else -half_w - d_max
            v_along = state.v[m] * float(
                np.cos(state.psi[m] - lane.heading_at(np.array([s_min]))[0])
            )
            for i in drivers:
                front = state.s[i, self.target] + state.length[i] / 2.0
                if s_max <= front or s_min - front > cfg.yield_range:
                    continue
                traits = self.traits[state.ids[i]]
                reach = (
                    half_w if cfg.zone_a == "lane" else state.width[i] / 2.0 + cfg.zone_a_clearance
                )
                in_a = d_max > -reach and d_min < reach
                zone = "A" if in_a else ("B" if outside <= cfg.zone_b_base + traits.eta_p else "")
                if zone:
                    active[(state.ids[i], state.ids[m])] = (zone, s_min - front, v_along)
        commands: dict[str, float] = {}
        for key, (zone, gap, v_lead) in sorted(active.items()):
            enc = self._open.get(key)
            if enc is None:
                draw = bool(self.rng.random() < self.traits[key[0]].eta_c)
                enc = Encounter(key[0], key[1], state.t, zone, draw, state.t)
                self._open[key] = enc
                self.encounters.append(enc)
            enc.last_seen = state.t
            enc.forced |= zone == "A"
            if zone == "A" or enc.yields:
                i = state.index(key[0])
                net_gap = max(gap - self.traits[key[0]].min_gap, 0.01)
                v_i = float(state.v[i])
                v_cmd = libsumo.vehicle.getFollowSpeed(
                    key[0], v_i, net_gap, max(v_lead, 0.0), EMERGENCY_DECEL
                )
                v_cmd = max(v_cmd, v_i - EMERGENCY_DECEL * cfg.step_length, 0.0)
                commands[key[0]] = min(commands.get(key[0], np.inf), v_cmd)
        for key in [k for k, e in self._open.items() if k not in active]:
            if state.t - self._open[key].last_seen >= cfg.encounter_release:
                self._close(key, state.t)
        for vid, v_cmd in commands.items():
            if vid not in self._commanded:
                libsumo.vehicle.setSpeedMode(vid, SPEED_MODE_YIELD)
            libsumo.vehicle.setSpeed(vid, float(v_cmd))
        for vid in self._commanded - set(commands):
            libsumo.vehicle.setSpeed(vid, -1.0)
            libsumo.vehicle.setSpeedMode(vid, SPEED_MODE_DEFAULT)
        self._commanded = set(commands)

    def yielding(self) -> set[str]:
        """Drivers under a yield command this step."""
        return set(self._commanded)

    def _close(self, key: tuple[str, str], t: float | None) -> None:
        enc = self._open.pop(key)
        enc.t_end = t
