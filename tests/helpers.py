"""Planners and staging tools used by the tests (real SUMO, real filters: nothing mocked)."""

from __future__ import annotations

import dataclasses
import math
import os
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from cosim.config import RunConfig
from nnmpc.geometry import Polyline
from nnmpc.interface import AgentEstimate, Planner, PlannerInput, PlannerOutput, RoadContext
from sumo_scenarios import get_scenario


class OffsetPlanner(Planner):
    """Drive along the source lane at lateral offset ``offset`` [m] (to the left) and ``speed``."""

    name = "offset"

    def __init__(self, offset: float, speed: float, horizon: int = 24, dt: float = 0.1) -> None:
        super().__init__()
        self.offset, self.speed, self.n, self.dt = offset, speed, horizon, dt

    def _plan(self, inp: PlannerInput) -> PlannerOutput:
        lane = inp.road.source_line
        s0 = float(lane.project(inp.ego.xy)[0][0])
        s = s0 + self.speed * self.dt * np.arange(1, self.n + 1) + 2.0
        pts = lane.point_at(s)
        psi = lane.heading_at(s)
        pts = pts + self.offset * np.column_stack([-np.sin(psi), np.cos(psi)])
        return PlannerOutput(np.column_stack([pts, np.full(self.n, self.speed)]), self.dt, "offset")


HANG_GUARD = 600.0  # [s] only a hung test waits this long: the tests wait on events


def wait_until(condition: Callable[[], bool], going: Callable[[], bool] = lambda: True) -> bool:
    """Poll ``condition`` until it holds (True) or ``going`` stops holding (False, e.g. the
    process watched has ended), however slow the machine: no deadline of its own (a hung
    process is caught by ``going``, or by CI's own limit)."""
    while not condition():
        if not going():
            return False
        time.sleep(0.05)
    return True


def config(preset: str = "agg-sparse", seed: int = 0, **sections) -> RunConfig:
    """A run configuration for ``preset``; ``sections`` replace fields (sim={"time_limit": 5})."""
    cfg = RunConfig(scenario=get_scenario(preset, seed))
    for section, values in sections.items():
        if section in ("road", "traffic"):
            sub = dataclasses.replace(getattr(cfg.scenario, section), **values)
            cfg = dataclasses.replace(
                cfg, scenario=dataclasses.replace(cfg.scenario, **{section: sub})
            )
        elif section == "scenario":
            cfg = dataclasses.replace(cfg, scenario=dataclasses.replace(cfg.scenario, **values))
        else:
            sub = dataclasses.replace(getattr(cfg, section), **values)
            cfg = dataclasses.replace(cfg, **{section: sub})
    return cfg


def follower_behind(sim, lane: int, s_ref: float) -> str:
    """Id of the vehicle in ``lane`` whose front is nearest behind arc length ``s_ref``."""
    st = sim.state
    best, best_gap = None, np.inf
    for k, vid in enumerate(st.ids):
        if st.lane[k] != lane:
            continue
        gap = s_ref - (st.s[k, lane] + st.length[k] / 2)
        if 0 < gap < best_gap:
            best, best_gap = vid, gap
    assert best is not None, "no follower found"
    return best


def shift_ego(sim, lateral: float) -> None:
    """Stage: move the ego's true pose ``lateral`` metres to its left (before the first tick).

    For a run with ``sensors.settled_start`` off: a filter settled on the ego's past where it
    was would take seconds to follow the jump."""
    x, y, psi, _ = sim.z_true
    sim.z_true[0] = x - lateral * np.sin(psi)
    sim.z_true[1] = y + lateral * np.cos(psi)


def encounter_outcome(sim, follower: str, seconds: float) -> tuple[bool, float]:
    """Tick ``seconds``; (whether ``follower`` got past the ego's front, its minimum speed)."""
    from sumo_scenarios import EGO_ID

    passed, v_min = False, np.inf
    for _ in range(int(round(seconds / sim.dt))):
        sim.step()
        if sim.outcome is not None:
            break
        st = sim.state
        k, e = st.index(follower), st.index(EGO_ID)
        tgt = sim.target
        passed |= st.s[k, tgt] - st.length[k] / 2 > st.s[e, tgt] + st.length[e] / 2
        v_min = min(v_min, float(st.v[k]))
    return passed, v_min


# a folder: a blocking planner's process touches a file named by its pid there when it blocks
BLOCKED_MARKS = "LANECHANGE_TEST_BLOCKED"


class _FailingPlanner(Planner):
    """Keeps the lane at 3 m/s, then fails ``after`` seconds into the run: ``mode`` ``raise``
    raises, ``crash`` kills its own process with SIGSEGV (as a crash inside libsumo would),
    ``block`` never returns (a hung run, whatever the machine's speed)."""

    name = "failing"

    def __init__(self, mode: str, after: float = 0.5) -> None:
        super().__init__()
        self.inner = OffsetPlanner(0.0, 3.0)
        self.mode, self.after = mode, after

    def _plan(self, inp: PlannerInput) -> PlannerOutput:
        if inp.t >= self.after:
            if self.mode == "block":  # until told, and nothing tells it: the run hangs
                marks = os.environ.get(BLOCKED_MARKS)
                if marks:  # say so, for a test that waits until the runs are inside
                    (Path(marks) / str(os.getpid())).touch()
                threading.Event().wait()
            if self.mode == "crash":
                import signal

                os.kill(os.getpid(), signal.SIGSEGV)
            raise RuntimeError("injected planner failure")
        return self.inner._plan(inp)


def raising_planner(config: RunConfig) -> Planner:
    """``cosim batch --planners tests.helpers:raising_planner``: raises 0.5 s into the run."""
    return _FailingPlanner("raise")


def crashing_planner(config: RunConfig) -> Planner:
    """``cosim batch --planners tests.helpers:crashing_planner``: its process dies 0.5 s in."""
    return _FailingPlanner("crash")


def blocking_planner(config: RunConfig) -> Planner:
    """``cosim batch --planners tests.helpers:blocking_planner``: hangs 0.5 s into the run."""
    return _FailingPlanner("block")


def not_a_planner(config: RunConfig) -> object:
    """A ``module:factory`` that returns something else than a planner."""
    return "a string"


def buggy_nnmpc(config: RunConfig) -> Planner:
    """The NNMPC with a bug in its evaluation 0.5 s into the run (a ValueError)."""
    from nnmpc.nnmpc import NNMPCPlanner
    from nnmpc.prediction import ConstantVelocityPredictor

    class Buggy(NNMPCPlanner):
        def evaluate(self, inp, cands, agents):
            if inp.t >= 0.5:
                raise ValueError("injected bug in the evaluation")
            return super().evaluate(inp, cands, agents)

    return Buggy(predictor=ConstantVelocityPredictor())


def straight_road(theta: float = 0.0, dead_end: float = 180.0, goal: float = 200.0) -> RoadContext:
    """Two 3.2 m lanes 300 m long at heading ``theta`` [rad]: the source lane's centre through
    the origin, the target lane to its left, the dead end ``dead_end`` and the goal ``goal``
    metres along."""
    t = np.array([math.cos(theta), math.sin(theta)])
    n = np.array([-math.sin(theta), math.cos(theta)])
    s = np.linspace(0, 300, 61)[:, None]
    src = Polyline(s * t)
    tgt = Polyline(s * t + 3.2 * n)
    return RoadContext((src, tgt), 0, 1, 3.2, dead_end * t, theta, goal * t + 3.2 * n)


def track(vid, x, y, v, psi=0.0, dt=0.05, n_hist=60) -> AgentEstimate:
    """A 4 m x 1.8 m vehicle at (x, y) driving at ``v`` along ``psi`` for the last ``n_hist``
    samples spaced ``dt``."""
    k = np.arange(-n_hist + 1, 1)[:, None]
    hist = np.array([x, y]) + k * dt * v * np.array([math.cos(psi), math.sin(psi)])
    return AgentEstimate(vid, x, y, psi, v, 4.0, 1.8, hist)


def planner_input(ego, agents, road=None, t=0.0) -> PlannerInput:
    return PlannerInput(t, ego, tuple(agents), road or straight_road(), 0.05)


def normal_lanes(chain: dict) -> list[str]:
    """A layout chain's lanes without the junctions' own lanes between them (":<junction>_...")."""
    return [lane for lane in chain["lanes"] if not lane.startswith(":")]
