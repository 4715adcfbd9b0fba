"""The world the literature baselines reason in: two lanes, one dimension each, IDM drivers.

Everything is in the road frame of :meth:`nnmpc.interface.RoadContext.road_frame`: ``s`` [m]
along the source lane, 0 at the dead end (the broken car's rear), ``d`` [m] across it, positive
towards the target lane, whose centre is at ``d_t``.  A car is in a lane when its centre is
within half a lane width of the lane's centre; the ego's body *overlaps* a lane when any part
of its width does, and it *signals* when its edge is within ``SIGNAL_BAND`` of the boundary.

The three target-lane cars that matter for one merge are kept (both sources interact with one
vehicle at a time, paper §IV-D-2): ``j`` the *interacting driver*, the follower of the gap the
ego would enter now (the nearest target-lane car whose front is behind the ego's front); ``l``
the car ahead of it (the gap's leader); ``k`` the car behind it.  ``o`` is the nearest thing
ahead of the ego in the source lane, the dead end included.

Driver model: the intelligent driver model (IDM, Treiber, Hennecke and Helbing 2000),

    a = a_max [1 - (v / v0)^4 - (s* / gap)^2],   s* = s0 + max(0, v T + v dv / (2 sqrt(a_max b))),

with ``gap`` the bumper gap [m] to the leader and ``dv`` the closing speed [m/s].  ``l`` and
``o`` keep their speeds; ``k`` follows ``j`` (or the ego, once the ego's centre is in the lane
between them); ``j`` follows ``l``, or the ego when it *yields* (to the ego ahead of it,
signalling or merging) or when the ego's centre is in its lane ahead of it (a cut-in every
driver answers).  The ego's own longitudinal control is the same IDM at ``v_ref`` towards
whatever is ahead of it in every lane its body overlaps, capped by the method's chosen
acceleration: a = min(a_cmd, a_IDM), reached at the actuators' jerk; while it merges it
matches the target lane's cars ahead already, before its body reaches their lane; in the
source lane it waits ``wait_gap`` behind what is ahead (room to pull out) and closes to
``merge_gap`` only while merging.  Laterally it is a
kinematic car: its course angle psi to the lane turns towards the one that closes the offset
to the lateral goal at ``lat_omega`` (d'_want = lat_omega (d_goal - d), psi_want =
asin(d'_want / v) within ``heading_max``) in ``steer_lag`` seconds, at most v ``curvature_max``
and ``lat_accel`` / v a second, and d' = v sin(psi), s' = v cos(psi): it moves sideways only as
it moves on.

A collision is a longitudinal overlap of the ego's body with a car it overlaps across the road
(every car taken as wide as the ego, plus ``lat_margin``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from nnmpc.interface import AgentEstimate, PlannerInput, RoadContext
from nnmpc.prediction import history_step, resample_history
from nnmpc.vehicle import BicycleParams

SIGNAL_BAND = 0.2  # [m] the ego's edge this near the lane boundary (or beyond) signals
STANDING = 0.5  # [m/s] a driver behind the signalling ego slower than this has stopped for it
OBS_DT = 0.3  # [s] the step over which both baselines observe accelerations
FAR = 1e4  # [m] where a car that is not there is put (ahead for a leader, behind for a follower)


@dataclass(frozen=True)
class WorldParams:
    """The baselines' driver model, ego motion and scoring (our choices: the sources give none)."""

    idm_a: float = 1.5  # [m/s^2] IDM maximum acceleration
    idm_b: float = 2.0  # [m/s^2] IDM comfortable deceleration
    idm_T: float = 1.0  # [s] IDM time headway
    idm_s0: float = 2.0  # [m] IDM standstill gap
    speed_margin: float = 1.0  # [m/s] a driver's desired speed: its present one plus this
    lat_omega: float = 1.0  # [1/s] lateral response (a lane change takes about 3-4 s)
    lat_accel: float = 2.0  # [m/s^2] largest lateral acceleration
    steer_lag: float = 0.4  # [s]
    curvature_max: float = 0.19  # [1/m] tightest turn (0.5 rad of steering, 2.8 m wheelbase)
    lat_margin: float = 0.3  # [m] lateral clearance counted as overlap
    heading_max: float = 0.45  # [rad] largest angle of the ego's course to the lane
    wait_gap: float = 12.0  # [m] bumper gap to the source lane's obstacle where the ego waits
    merge_gap: float = 0.5  # [m] and the gap it may close to while it pulls out
    interaction_range: float = 25.0  # [m] behind the ego's front, where ``j`` is looked for
    safe_gap: float = 1.0  # [m] bumper gap below which a gap is penalised (plus 0.5 s x speed)
    w_progress: float = 1.0  # per m driven
    w_merge: float = 30.0  # once the ego's centre is in the target lane
    w_collision: float = 1000.0
    w_gap: float = 5.0  # per m^2 s of gap below the safe one
    w_accel: float = 0.5  # per (m/s^2)^2 s
    waypoint_dt: float = 0.1  # [s]
    waypoint_horizon: float = 3.0  # [s]

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"WorldParams.{f.name} must be finite and >= 0, got {value!r}")
        for name in (
            "idm_a",
            "idm_b",
            "idm_T",
            "lat_omega",
            "lat_accel",
            "steer_lag",
            "curvature_max",
            "heading_max",
            "waypoint_dt",
        ):
            if not getattr(self, name) > 0:
                raise ValueError(f"WorldParams.{name} must be > 0, got {getattr(self, name)!r}")
        if self.waypoint_horizon < self.waypoint_dt:
            raise ValueError("WorldParams.waypoint_horizon must be >= waypoint_dt")


@dataclass(frozen=True)
class Model:
    """What a rollout needs: the world's parameters and the ego's ``v_ref`` [m/s],
    acceleration bounds ``a_min`` < 0 < ``a_max`` [m/s^2] and the actuators' ``jerk`` [m/s^3]
    (the acceleration moves towards its command at most this fast, as the car's does)."""

    world: WorldParams
    v_ref: float
    a_min: float
    a_max: float
    jerk: float

    @classmethod
    def of(cls, world: WorldParams, vehicle: BicycleParams | None, v_ref: float) -> Model:
        """The model of ``world`` with ``vehicle``'s bounds (the defaults if None)."""
        vehicle = vehicle or BicycleParams()
        return cls(world, v_ref, vehicle.a_min, vehicle.a_max, vehicle.jerk_max)


def idm_accel(
    v: np.ndarray, v0: np.ndarray, gap: np.ndarray, dv: np.ndarray, p: WorldParams
) -> np.ndarray:
    """IDM acceleration [m/s^2] (module docstring) of followers at speed ``v`` wanting ``v0``,
    ``gap`` [m] behind a leader they close on at ``dv`` [m/s]; all arrays of one shape."""
    s_star = p.idm_s0 + np.maximum(0.0, v * p.idm_T + v * dv / (2.0 * math.sqrt(p.idm_a * p.idm_b)))
    free = 1.0 - (np.maximum(v, 0.0) / np.maximum(v0, 0.1)) ** 4
    return p.idm_a * (free - (s_star / np.maximum(gap, 0.1)) ** 2)


def observed_accel(agent: AgentEstimate, history_dt: float, dt: float, window: int) -> float:
    """Mean acceleration [m/s^2] along the agent's motion over its last ``window`` steps of
    ``dt`` [s] (a track shorter than that is extended back at its current velocity: no
    acceleration seen)."""
    stride = max(1, int(round(dt / history_dt)))
    h = resample_history(agent.history, stride, window + 2, history_step(agent.v, agent.psi, dt))
    v = np.linalg.norm(np.diff(h, axis=0), axis=1) / dt
    return float((v[-1] - v[0]) / (dt * (len(v) - 1)))


@dataclass(frozen=True)
class Car:
    """One car in the road frame: centre ``s`` [m], speed ``v`` [m/s], ``length`` [m]."""

    agent_id: str
    s: float
    v: float
    length: float


@dataclass(frozen=True)
class Scene:
    """The lane picture of one planning step (module docstring); ``j``, ``l``, ``k`` may be None."""

    s: float  # ego centre [m]
    d: float  # [m]
    v: float  # [m/s]
    psi: float  # [rad] course angle to the lane, positive towards the target
    a: float  # [m/s^2] the acceleration applied now
    length: float
    width: float
    d_t: float  # [m] target lane centre
    lane_width: float
    obstacle: Car  # ahead in the source lane (the dead end at least)
    j: Car | None
    l: Car | None  # noqa: E741 (the paper's letters)
    k: Car | None

    @property
    def boundary(self) -> float:
        """``d`` [m] of the boundary between the lanes."""
        return self.d_t / 2.0

    @property
    def d_signal(self) -> float:
        """The ego's waiting offset [m] while it signals: its edge half ``SIGNAL_BAND`` short
        of the boundary."""
        return self.boundary - self.width / 2.0 - SIGNAL_BAND / 2.0

    @property
    def committed(self) -> bool:
        """The ego's centre is in the target lane: the lane change goes on."""
        return self.d > self.boundary

    @property
    def merged(self) -> bool:
        """The ego is in the target lane, its body off the source lane."""
        return self.d - self.width / 2.0 > self.boundary


def scene_of(inp: PlannerInput, p: WorldParams) -> Scene:
    """The lane picture of ``inp`` (module docstring)."""
    road = inp.road
    ego = inp.ego
    d_t = road.target_offset()
    xy = np.array([[a.x, a.y] for a in inp.agents]).reshape(-1, 2)
    s_all, d_all = road.road_frame(np.vstack([ego.xy[None], xy]))
    s_e, d_e = float(s_all[0]), float(d_all[0])
    s_abs = s_e + road.dead_end_s
    heading = float(road.source_line.heading_at(np.array([s_abs]))[0])
    psi = road.side * math.remainder(ego.psi - heading, 2.0 * math.pi)
    half = road.lane_width / 2.0
    obstacle = Car("dead-end", 0.0, 0.0, 0.0)  # rear at the dead end: s = 0, no length
    target: list[Car] = []
    for a, s, d in zip(inp.agents, s_all[1:], d_all[1:], strict=True):
        car = Car(a.agent_id, float(s), a.v, a.length)
        if abs(d) < half and s > s_e and s - a.length / 2.0 < obstacle.s - obstacle.length / 2:
            obstacle = Car(a.agent_id, float(s), a.v, a.length)
        elif abs(d - d_t) < half:
            target.append(car)
    target.sort(key=lambda c: c.s)
    ego_front = s_e + ego.length / 2.0
    behind = [
        i for i, c in enumerate(target)
        if 0.0 <= ego_front - (c.s + c.length / 2.0) <= p.interaction_range
    ]  # fmt: skip
    jx = behind[-1] if behind else None
    if jx is None:  # no one to interact with: the gap is bounded by the next car back and ahead
        back = [i for i, c in enumerate(target) if c.s < s_e]
        jx_l = back[-1] + 1 if back else 0
        j, k = None, (target[back[-1]] if back else None)
        lead = target[jx_l] if jx_l < len(target) else None
    else:
        j = target[jx]
        k = target[jx - 1] if jx > 0 else None
        lead = target[jx + 1] if jx + 1 < len(target) else None
    return Scene(
        s_e, d_e, ego.v, psi, 0.0 if inp.ego_command is None else float(inp.ego_command[0]),
        ego.length, ego.width, d_t, road.lane_width,
        obstacle, j, lead, k,
    )  # fmt: skip


def signalling(d: np.ndarray, scene: Scene) -> np.ndarray:
    """Whether an ego at offset ``d`` [m] signals (its edge within ``SIGNAL_BAND`` of the
    boundary, or beyond)."""
    return d + scene.width / 2.0 >= scene.boundary - SIGNAL_BAND - 1e-9


@dataclass
class World:
    """Branches of one scene, arrays of one shape: the ego (``se``, ``ve``, ``de``, ``dr``) and
    the cars ``j``, ``k``, ``l``, ``o`` (centre ``s*``, speed ``v*``), plus what the scoring
    accumulates: ``merged`` (the ego's centre has been in the target lane) and ``crashed``."""

    se: np.ndarray
    ve: np.ndarray
    ae: np.ndarray
    de: np.ndarray
    psi: np.ndarray
    sj: np.ndarray
    vj: np.ndarray
    sk: np.ndarray
    vk: np.ndarray
    sl: np.ndarray
    vl: np.ndarray
    so: np.ndarray
    vo: np.ndarray
    merged: np.ndarray
    crashed: np.ndarray

    def take(self, index: np.ndarray) -> World:
        """The branches ``index`` (any integer array), e.g. each repeated for its children."""
        return World(**{f.name: getattr(self, f.name)[index] for f in fields(self)})


def overlaps(w: World, scene: Scene, p: WorldParams) -> tuple[np.ndarray, np.ndarray]:
    """Whether the ego overlaps, across the road, the cars centred in the source lane and those
    in the target lane (every car as wide as the ego, plus ``lat_margin``).  The ego's body is
    turned by its course angle psi to the lane, which widens it across the road
    to w cos(psi) + l |sin(psi)|."""
    psi = w.psi
    half = 0.5 * (scene.width * np.cos(psi) + scene.length * np.abs(np.sin(psi)))
    reach = half + scene.width / 2.0 + p.lat_margin
    return w.de < reach, w.de > scene.d_t - reach


def world_of(scene: Scene) -> World:
    """One branch: the scene as it is now."""
    j = scene.j or Car("", -FAR, 0.0, 0.0)
    k = scene.k or Car("", -FAR - 10.0, 0.0, 0.0)
    lead = scene.l or Car("", FAR, scene.v, 0.0)
    o = scene.obstacle
    vals = dict(
        se=scene.s, ve=scene.v, ae=scene.a, de=scene.d, psi=scene.psi, sj=j.s, vj=j.v,
        sk=k.s, vk=k.v, sl=lead.s, vl=lead.v, so=o.s - o.length / 2.0, vo=o.v,
    )  # fmt: skip
    w = {name: np.array([value], dtype=float) for name, value in vals.items()}
    return World(**w, merged=np.array([scene.committed]), crashed=np.array([False]))


def _lengths(scene: Scene) -> tuple[float, float, float]:
    """Lengths [m] of ``j``, ``k``, ``l`` (0 for a car that is not there)."""
    lj, lk, ll = ((c.length if c else 0.0) for c in (scene.j, scene.k, scene.l))
    return lj, lk, ll


def step_world(
    w: World,
    scene: Scene,
    a_cmd: np.ndarray,
    d_goal: np.ndarray,
    j_yields: np.ndarray,
    dt: float,
    model: Model,
) -> tuple[World, np.ndarray]:
    """Advance every branch by ``dt`` [s] under the ego's ``a_cmd`` [m/s^2] and lateral goal
    ``d_goal`` [m] and ``j``'s choice ``j_yields`` (arrays of the branches' shape), the models
    of the module docstring; returns the new world and the step's cost per branch:

        dt (w_gap sum(max(0, g_safe - gap)^2) + w_accel a^2) - w_progress ds
        + w_collision [first collision] - w_merge [first time the centre is in the target lane].
    """
    p = model.world
    lj, lk, ll = _lengths(scene)
    le, bd = scene.length, scene.boundary
    in_tgt = w.de > bd  # the ego's centre in the target lane: every driver answers it
    over_src, over_tgt = overlaps(w, scene, p)
    rear_e = w.se - le / 2.0
    m = p.speed_margin
    # j: follows l, or the ego ahead of it when it yields or the ego has cut in
    ego_leads_j = (w.se > w.sj) & (in_tgt | j_yields)
    gap_j = np.where(ego_leads_j, rear_e, w.sl - ll / 2.0) - (w.sj + lj / 2.0)
    lead_vj = np.where(ego_leads_j, w.ve, w.vl)
    aj = idm_accel(w.vj, w.vj + m, gap_j, w.vj - lead_vj, p)
    # k: follows j, or the ego cut in between them
    ego_leads_k = in_tgt & (w.se > w.sk) & (w.se < w.sj)
    gap_k = np.where(ego_leads_k, rear_e, w.sj - lj / 2.0) - (w.sk + lk / 2.0)
    ak = idm_accel(w.vk, w.vk + m, gap_k, w.vk - np.where(ego_leads_k, w.ve, w.vj), p)
    a_idm = _ego_idm(w, scene, d_goal, over_src, over_tgt, model)
    want_a = np.clip(np.minimum(a_cmd, a_idm), model.a_min, model.a_max)
    ae = w.ae + np.clip(want_a - w.ae, -model.jerk * dt, model.jerk * dt)

    def advance(s, v, a):
        v_new = np.maximum(v + a * dt, 0.0)
        return s + 0.5 * (v + v_new) * dt, v_new

    v_e = np.maximum(w.ve, 1e-3)
    want = np.clip(p.lat_omega * (d_goal - w.de) / v_e, -1.0, 1.0)
    psi_want = np.clip(np.arcsin(want), -p.heading_max, p.heading_max)
    rate_max = np.minimum(w.ve * p.curvature_max, p.lat_accel / v_e)
    psi = w.psi + np.clip((psi_want - w.psi) / p.steer_lag, -rate_max, rate_max) * dt
    ve = np.maximum(w.ve + ae * dt, 0.0)
    dist = 0.5 * (w.ve + ve) * dt
    se, de = w.se + dist * np.cos(psi), w.de + dist * np.sin(psi)
    sj, vj = advance(w.sj, w.vj, aj)
    sk, vk = advance(w.sk, w.vk, ak)
    new = World(
        se, ve, ae, de, psi, sj, vj, sk, vk, w.sl + w.vl * dt, w.vl, w.so + w.vo * dt, w.vo,
        w.merged, w.crashed,
    )  # fmt: skip
    crash, gap_pen = _contact(new, scene, p)
    just_merged = (new.de > bd) & ~w.merged & ~(crash | w.crashed)
    cost = (
        dt * (p.w_gap * gap_pen + p.w_accel * ae**2)
        - p.w_progress * (se - w.se)
        + p.w_collision * (crash & ~w.crashed)
        - p.w_merge * just_merged
    )
    new.merged = w.merged | just_merged
    new.crashed = w.crashed | crash
    return new, cost


def _ego_idm(
    w: World, scene: Scene, d_goal: np.ndarray, over_src: np.ndarray, over_tgt: np.ndarray,
    model: Model,
) -> np.ndarray:  # fmt: skip
    """The ego's IDM acceleration [m/s^2] per branch (module docstring): towards the nearest
    thing ahead in every lane it overlaps, or merges into."""
    p = model.world
    lj, lk, ll = _lengths(scene)
    bd, rear_e, front_e = scene.boundary, w.se - scene.length / 2.0, w.se + scene.length / 2.0
    # the ego: IDM at v_ref towards the nearest thing ahead in every lane it overlaps; in the
    # source lane it waits wait_gap short of what is ahead (room to pull out), and closes to
    # merge_gap only while it pulls out
    gap_e = np.full_like(w.se, FAR)
    lead_ve = np.asarray(w.ve, dtype=float).copy()
    kept = np.where(d_goal > bd, p.merge_gap, p.wait_gap) - p.idm_s0
    to_tgt = over_tgt | (d_goal > bd)  # merging, it matches the target lane's cars ahead
    for s_c, v_c, l_c, cond in (
        (w.so, w.vo, kept, over_src),
        (w.sl - ll / 2.0, w.vl, 0.0, to_tgt),
        (w.sj - lj / 2.0, w.vj, 0.0, to_tgt & (w.sj > w.se)),
        (w.sk - lk / 2.0, w.vk, 0.0, to_tgt & (w.sk > w.se)),
    ):
        g = s_c - l_c - front_e
        nearer = cond & (g < gap_e) & (s_c > rear_e)
        gap_e = np.where(nearer, g, gap_e)
        lead_ve = np.where(nearer, v_c, lead_ve)
    return idm_accel(w.ve, np.full_like(w.ve, model.v_ref), gap_e, w.ve - lead_ve, p)


def _contact(w: World, scene: Scene, p: WorldParams) -> tuple[np.ndarray, np.ndarray]:
    """Collisions (bool) and the summed squared shortfall of the gaps [m^2] per branch."""
    lj, lk, ll = _lengths(scene)
    le = scene.length
    over_src, over_tgt = overlaps(w, scene, p)
    crash = over_src & (w.so - (w.se + le / 2.0) < 0.0)
    pen = np.zeros_like(w.se)
    for s_c, v_c, l_c in ((w.sj, w.vj, lj), (w.sk, w.vk, lk), (w.sl, w.vl, ll)):
        reach = (le + l_c) / 2.0
        crash = crash | (over_tgt & (np.abs(w.se - s_c) < reach))
        ahead = s_c >= w.se
        gap = np.abs(w.se - s_c) - reach
        need = p.safe_gap + 0.5 * np.where(ahead, w.ve, v_c)
        pen = pen + np.where(over_tgt, np.maximum(0.0, need - gap) ** 2, 0.0)
    return crash, pen


def ego_waypoints(
    inp: PlannerInput, scene: Scene, a_cmd: float, d_goal: float, model: Model
) -> np.ndarray:
    """The ego's planned motion under ``a_cmd`` and ``d_goal`` (held), the others not yielding,
    as waypoints (x, y, v) (n, 3) every ``waypoint_dt`` over ``waypoint_horizon``."""
    p = model.world
    n = int(round(p.waypoint_horizon / p.waypoint_dt))
    w = world_of(scene)
    s, d, v = np.empty(n), np.empty(n), np.empty(n)
    a, g, no = np.array([a_cmd]), np.array([d_goal]), np.array([False])
    for i in range(n):
        w, _ = step_world(w, scene, a, g, no, p.waypoint_dt, model)
        s[i], d[i], v[i] = w.se[0], w.de[0], w.ve[0]
    return np.column_stack([road_xy(inp.road, s, d), v])


def road_xy(road: RoadContext, s: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Road-frame points (``s`` from the dead end, ``d`` towards the target) -> world (n, 2)."""
    s_abs = np.asarray(s, dtype=float) + road.dead_end_s
    h = road.source_line.heading_at(s_abs)
    left = np.column_stack([-np.sin(h), np.cos(h)])
    return road.source_line.point_at(s_abs) + (road.side * np.asarray(d))[:, None] * left
