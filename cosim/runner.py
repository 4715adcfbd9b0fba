"""Run one scenario into an output folder (``cosim run``).

Outputs are written into a hidden sibling folder and renamed into place at the end, so an
interrupted or failed run never leaves a half-written ``--out`` behind.  A run that fails inside
the simulation still yields a complete folder, with outcome ``error`` and the reason in
``detail``.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from tqdm import tqdm

from cosim.config import RunConfig
from cosim.planners import make_planner
from cosim.simulation import Simulation
from cosim.usage import check_writable
from cosim.views.plot import plot_run
from cosim.views.replay import write_replay_files
from nnmpc.geometry import Polyline
from nnmpc.interface import RoadContext
from sumo_scenarios import build

log = logging.getLogger("cosim.run")


def prepare(config: RunConfig) -> Simulation:
    """Validate everything a user can get wrong before anything is written.

    Raises ``KeyError`` (unknown planner), ``ValueError`` / ``ScenarioError`` (bad scenario).
    """
    planner = make_planner(config)
    log.info("planner %s (%s)", config.planner.name, type(planner).__name__)
    files = build(config.scenario)
    log.info("scenario %s seed %d: %s", config.scenario.name, config.scenario.seed, files.net_file)
    return Simulation(config, planner, files=files)


def check_out_dir(out: Path, marker: str | tuple[str, ...] = "summary.json") -> Path:
    """``out`` resolved, or ``ValueError`` if writing there could destroy something else.

    An existing folder is replaced only when it is empty or holds a previous output (one of the
    ``marker`` files), and never when it is the working folder or one of its parents.
    """
    markers = (marker,) if isinstance(marker, str) else marker
    check_writable(out)
    out = Path(out).resolve()
    cwd = Path.cwd().resolve()
    if out == cwd or out in cwd.parents:
        raise ValueError(f"--out {str(out)!r} is the working folder or one of its parents")
    if out.exists():
        if not out.is_dir():
            raise ValueError(f"--out {str(out)!r} exists and is not a folder")
        if any(out.iterdir()) and not any((out / m).is_file() for m in markers):
            raise ValueError(f"--out {str(out)!r} exists and holds no previous {markers[0]}")
    return out


@contextlib.contextmanager
def atomic_dir(out: Path, marker: str = "summary.json") -> Iterator[Path]:
    """Yield a hidden sibling of ``out`` to write into; it replaces ``out`` on success.

    On any exception the sibling and the parent folders created for it are removed, so that
    nothing half-written is left behind.  ``out`` is checked by :func:`check_out_dir`.
    """
    out = check_out_dir(out, marker)
    created = [p for p in (out.parent, *out.parent.parents) if not p.exists()]
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.parent / f".{out.name}.tmp-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    try:
        yield tmp
        if out.exists():
            shutil.rmtree(out)
        tmp.rename(out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        for folder in created:  # innermost first
            try:
                folder.rmdir()
            except OSError:
                break
        raise


def run_to_dir(config: RunConfig, out: Path, progress: bool = False) -> dict:
    """Run ``config``; write summary.json, trajectories.parquet, ego.parquet, plans.parquet,
    road.json, fcd.xml with what sumo-gui needs to replay it (``cosim.views.replay``), plot.png.
    ``progress``: a progress line of the simulated time on
    stderr."""
    sim = prepare(config)
    with atomic_dir(out) as tmp:
        if config.sim.fcd_output:
            sim.fcd_file = tmp / "fcd.xml"
        bar = tqdm(
            total=config.sim.time_limit, disable=not progress,
            bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} s simulated [{elapsed}]",
        )  # fmt: skip
        try:
            wall = sim.run_captured(lambda t: bar.update(t - bar.n))
        finally:
            bar.update(max(0.0, sim.steps * sim.dt - bar.n))  # the last part-second
            bar.close()
        summary = sim.summary(wall)  # a failed run still fills the folder
        log.info("%s after %.1f s simulated, %.1f s wall", summary["outcome"], sim.t, wall)
        traj = sim.trajectories()
        traj.to_parquet(tmp / "trajectories.parquet", index=False)
        sim.ego_log().to_parquet(tmp / "ego.parquet", index=False)
        sim.plans_log().to_parquet(tmp / "plans.parquet", index=False)
        if hasattr(sim, "context"):
            (tmp / "road.json").write_text(json.dumps(road_to_json(sim.context)))
        if config.sim.fcd_output:
            write_replay_files(
                tmp, sim.files.net_file, sim.files.route_file, config.sim.step_length, sim.t
            )
        if len(traj) and hasattr(sim, "context"):
            plot_run(traj, sim.context, summary, tmp / "plot.png", sim.ego_log())
        (tmp / "summary.json").write_text(json.dumps(json_safe(summary), indent=1))
    return summary


def road_to_json(road: RoadContext) -> dict:
    """The road of a run (``road.json``): lane centre lines as point lists [m], the source and
    target lane indices, lane width [m], dead end and goal points [m], road heading [rad]."""
    return {
        "lanes": [lane.points.tolist() for lane in road.lanes],
        "source": road.source,
        "target": road.target,
        "lane_width": road.lane_width,
        "dead_end": road.dead_end.tolist(),
        "goal": road.goal.tolist(),
        "road_heading": road.road_heading,
    }


def road_from_json(data: dict) -> RoadContext:
    """The :class:`RoadContext` of ``road.json``."""
    return RoadContext(
        lanes=tuple(Polyline(np.asarray(pts, dtype=float)) for pts in data["lanes"]),
        source=int(data["source"]),
        target=int(data["target"]),
        lane_width=float(data["lane_width"]),
        dead_end=np.asarray(data["dead_end"], dtype=float),
        road_heading=float(data["road_heading"]),
        goal=np.asarray(data["goal"], dtype=float),
    )


def json_safe(obj):
    """``obj`` with numpy scalars as Python numbers and NaN / inf as None (strict JSON)."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj
