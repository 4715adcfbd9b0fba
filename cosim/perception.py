"""What the ego knows: its noisy sensors, its own filter and the tracks of the vehicles it sees.

Each tick ``observe`` draws the measurements of the true state (the ego's fix, then the
vehicles within ``sensors.range``), runs the ego's filter (``sensors.ego_filter``) and one
Kalman filter per perceived vehicle (``TrackBank``), and appends the filtered positions to
position histories of ``sensors.history`` samples (what the predictor reads).  A vehicle not
perceived for ``TRACK_TIMEOUT`` is forgotten.  Nothing here knows of SUMO: the true state comes
in as a ``TrafficState`` and the ego's true z = [x, y, psi, v].
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from cosim.config import SensorConfig
from cosim.sensors import NoisySensors, TrackBank, make_ego_estimator
from cosim.traffic import TrafficState
from nnmpc.geometry import Polyline, norm2
from nnmpc.interface import AgentEstimate
from nnmpc.vehicle import BicycleParams

TRACK_TIMEOUT = 1.0  # [s] a track not perceived this long is dropped


def _driven_back(z: np.ndarray, back: float) -> np.ndarray:
    """The state z = [x, y, psi, v] (4,) ``back`` [s] earlier, driving straight at speed v."""
    x, y, psi, v = z
    return np.array([x - back * v * np.cos(psi), y - back * v * np.sin(psi), psi, v])


class History:
    """The last ``maxlen`` positions (2,) [m] appended, read as one (n, 2) array, oldest first.

    Each sample is written twice, at ``k`` and ``k + maxlen`` of a (2 maxlen, 2) buffer, so
    that the last ``maxlen`` are always one contiguous slice: reading costs one copy, not one
    conversion per sample (``np.array`` of a deque of 60 rows took most of a planning input).
    """

    def __init__(self, maxlen: int) -> None:
        self.maxlen = maxlen
        self._buf = np.empty((2 * maxlen, 2))
        self._n = 0

    def append(self, xy: np.ndarray) -> None:
        k = self._n % self.maxlen
        self._buf[k] = self._buf[k + self.maxlen] = xy
        self._n += 1

    def __len__(self) -> int:
        return min(self._n, self.maxlen)

    def array(self) -> np.ndarray:
        """A copy of the samples held, (len(self), 2), oldest first."""
        if self._n <= self.maxlen:
            return self._buf[: self._n].copy()
        k = self._n % self.maxlen
        return self._buf[k : k + self.maxlen].copy()


@dataclass
class Track:
    """What the ego knows of a perceived vehicle besides its filter (``Perception.bank``)."""

    length: float
    width: float
    last_seen: float
    history: History


class Perception:
    """The ego's sensors and filters; ``start`` with the first fix, then ``observe`` per tick.

    ``rng``: the sensors' noise generator; ``dt`` [s] the tick.
    """

    def __init__(
        self, config: SensorConfig, vehicle: BicycleParams, rng: np.random.Generator, dt: float
    ) -> None:
        self.config = config
        self.vehicle = vehicle
        self.dt = dt
        self.sensors = NoisySensors(config, rng)
        self.bank = TrackBank(self.sensors, dt)
        self.tracks: dict[str, Track] = {}
        self.ego_history = History(config.history)
        self.ego_filter = None  # the first fix makes it (start)
        self._observed = 0

    def start(
        self,
        z_true: np.ndarray,
        source_lane: Polyline,
        st: TrafficState | None = None,
        ego_index: int | None = None,
    ) -> None:
        """The ego's filter from a first fix of ``z_true``, its heading prior the source lane's
        direction there (``sensors.heading_prior_std``).

        With ``sensors.settled_start`` and the first state ``st`` (the ego at ``ego_index``),
        the run begins mid-drive: the filters first see the ``sensors.history`` - 1 samples
        before t = 0 of the ego and of every vehicle in range then, each having driven
        straight on at its speed, x(-k dt) = x(0) - k dt v (cos psi, sin psi), measured by the
        same noisy sensors.  So the first plan sees tracks whose velocity has been measured and
        histories as long as later ones, not vehicles at rest in a filter that has just begun.
        """
        k_past = self.config.history - 1 if self.config.settled_start and st is not None else 0
        z_true = np.asarray(z_true, dtype=float)
        first_fix = self.sensors.ego(_driven_back(z_true, k_past * self.dt))
        lane_psi = float(source_lane.heading_at(source_lane.project(first_fix[None, :2])[0])[0])
        self.ego_filter = make_ego_estimator(
            self.config.ego_filter,
            first_fix,
            self.vehicle,
            self.sensors,
            (lane_psi, self.config.heading_prior_std),
        )
        if not k_past:
            return
        seen = self._seen(st, ego_index)
        heading = np.column_stack([np.cos(st.psi[seen]), np.sin(st.psi[seen])])
        for k in range(k_past, 0, -1):
            back = k * self.dt
            if k < k_past:
                self.ego_filter.predict(np.zeros(2), self.dt)
            self.ego_filter.update(self.sensors.ego(_driven_back(z_true, back)))
            self.ego_history.append(self.ego_filter.state[:2])
            self._fixes(st, seen, st.xy[seen] - back * st.v[seen, None] * heading, st.t - back)
        self._observed = k_past

    def _seen(self, st: TrafficState, ego_index: int) -> np.ndarray:
        """Indices into ``st`` of the vehicles within ``sensors.range`` of the ego."""
        seen = np.flatnonzero(norm2(st.xy - st.xy[ego_index]) <= self.config.range)
        return seen[seen != ego_index]

    def _fixes(self, st: TrafficState, seen: np.ndarray, xy: np.ndarray, t: float) -> None:
        """Noisy fixes of vehicles ``seen`` (indices into ``st``) truly at centres ``xy``
        (K, 2) at time ``t`` through their filters; a vehicle seen first gets a filter and a
        track.  Each track's history then ends with its filtered position."""
        meas = self.sensors.others(xy[:, 0], xy[:, 1], st.psi[seen])
        bank = self.bank
        known = np.array([st.ids[k] in bank.row for k in seen], dtype=bool)
        for k, m in zip(seen[~known], meas[~known], strict=True):
            bank.add(st.ids[k], m)
            self.tracks[st.ids[k]] = Track(
                float(st.length[k]), float(st.width[k]), t, History(self.config.history)
            )
        bank.step(np.array([bank.row[st.ids[k]] for k in seen[known]], dtype=int), meas[known])
        for k in seen:
            track = self.tracks[st.ids[k]]
            track.last_seen = t
            track.history.append(bank.x[bank.row[st.ids[k]], :2])

    @property
    def ego_estimate(self) -> np.ndarray:
        """The ego's filtered (x, y, psi, v) (4,)."""
        return self.ego_filter.state

    def observe(self, st: TrafficState, ego_index: int, z_true: np.ndarray, u: np.ndarray) -> None:
        """One tick's measurements of ``st`` (the ego at ``ego_index``, truly at ``z_true``,
        applying ``u`` = (a, delta) since the last tick) through the filters."""
        if self._observed > 0:
            self.ego_filter.predict(u, self.dt)
        self._observed += 1
        self.ego_filter.update(self.sensors.ego(z_true))
        self.ego_history.append(self.ego_filter.state[:2])
        seen = self._seen(st, ego_index)
        self._fixes(st, seen, st.xy[seen], st.t)
        self.forget({v for v, tr in self.tracks.items() if st.t - tr.last_seen > TRACK_TIMEOUT})

    def forget(self, ids: set[str]) -> None:
        """Drop the tracks (and their filters) of vehicles ``ids``, where there are any."""
        gone = ids & self.tracks.keys()
        for vid in gone:
            del self.tracks[vid]
        if gone:
            self.bank.remove(gone)

    def current_tracks(self, t: float) -> tuple[list[str], np.ndarray]:
        """The vehicles perceived at time ``t``: their ids and filtered (x, y, psi, v) (n, 4)."""
        now = [vid for vid, tr in self.tracks.items() if tr.last_seen >= t]
        return now, self.bank.pose_speed(np.array([self.bank.row[v] for v in now], int))

    def track_lengths(self, ids: list[str]) -> list[float]:
        """The lengths [m] of perceived vehicles ``ids``."""
        return [self.tracks[vid].length for vid in ids]

    def agents(self, t: float) -> tuple[AgentEstimate, ...]:
        """The vehicles perceived at ``t`` as the planner sees them, histories included."""
        now, poses = self.current_tracks(t)
        agents = []
        for vid, (ax, ay, apsi, av) in zip(now, poses.tolist(), strict=True):
            tr = self.tracks[vid]
            agents.append(
                AgentEstimate(vid, ax, ay, apsi, av, tr.length, tr.width, tr.history.array())
            )
        return tuple(agents)


class GroundTruth(Perception):
    """``sensors.truth``: the ego and the vehicles within ``sensors.range`` as they truly are,
    no noise and no filters (a world for learning agents and oracle studies, not the paper's
    setting).  The same interface as :class:`Perception`.  Each tick costs one snapshot kept in
    a ring of ``sensors.history``; the vehicles' position histories are read from it only when
    a planner asks (:meth:`agents`)."""

    def start(
        self,
        z_true: np.ndarray,
        source_lane: Polyline,
        st: TrafficState | None = None,
        ego_index: int | None = None,
    ) -> None:
        """True states need no settling: a short history is extended back at the true
        velocity where it is read (``nnmpc.prediction.resample_history``)."""
        self._ego = np.asarray(z_true, dtype=float).copy()
        # the last ``sensors.history`` true states, kept by reference: what is in range is
        # worked out only when asked (a learning agent asks once per decision, not per tick)
        self._ring: deque[tuple[TrafficState, int]] = deque(maxlen=self.config.history)
        self._view: tuple[list[str], np.ndarray, np.ndarray] | None = (
            [], np.zeros((0, 4)), np.zeros((0, 2))
        )  # fmt: skip

    @property
    def ego_estimate(self) -> np.ndarray:
        return self._ego

    def observe(self, st: TrafficState, ego_index: int, z_true: np.ndarray, u: np.ndarray) -> None:
        self._ego = np.asarray(z_true, dtype=float).copy()
        self.ego_history.append(self._ego[:2])
        self._ring.append((st, ego_index))
        self._view = None

    def _in_range(self) -> tuple[list[str], np.ndarray, np.ndarray]:
        """Of the last state: the ids in range, their (x, y, psi, v) (n, 4), (length, width)
        (n, 2)."""
        if self._view is None:
            st, ego = self._ring[-1]
            seen = np.flatnonzero(norm2(st.xy - st.xy[ego]) <= self.config.range)
            seen = seen[seen != ego]
            self._view = (
                [st.ids[k] for k in seen],
                np.column_stack([st.xy[seen], st.psi[seen], st.v[seen]]),
                np.column_stack([st.length[seen], st.width[seen]]),
            )
        return self._view

    def forget(self, ids: set[str]) -> None:
        """Nothing to drop: only the vehicles in range now are perceived."""

    def current_tracks(self, t: float) -> tuple[list[str], np.ndarray]:
        """The vehicles within range at the last observation: ids and true (x, y, psi, v)."""
        ids, poses, _ = self._in_range()
        return list(ids), poses.copy()

    def track_lengths(self, ids: list[str]) -> list[float]:
        seen, _, sizes = self._in_range()
        rows = {vid: r for r, vid in enumerate(seen)}
        return [float(sizes[rows[vid], 0]) for vid in ids]

    def agents(self, t: float) -> tuple[AgentEstimate, ...]:
        """The vehicles in range with their true positions over the ring, oldest first."""
        ids, poses, sizes = self._in_range()
        rows = [dict(zip(st.ids, range(len(st.ids)), strict=True)) for st, _ in self._ring]
        agents = []
        for r, vid in enumerate(ids):
            hist = np.array(
                [st.xy[at[vid]] for (st, _), at in zip(self._ring, rows, strict=True) if vid in at]
            )
            (ax, ay, apsi, av), (length, width) = poses[r].tolist(), sizes[r]
            agents.append(AgentEstimate(vid, ax, ay, apsi, av, float(length), float(width), hist))
        return tuple(agents)
