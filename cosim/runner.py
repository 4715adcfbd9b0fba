"""Run one scenario into an output folder (``cosim run``).

Outputs are written into a hidden sibling folder and renamed into place at the end, so an
interrupted or failed run never leaves a half-written ``--out`` behind.  A run that fails inside
the simulation still yields a complete folder, with outcome ``error`` and the reason in
``detail``.
"""

from __future__ import annotations

import contextlib
import fcntl
import functools
import json
import logging
import os
import shutil
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
from tqdm import tqdm

from cosim.bridge import SumoRefused
from cosim.config import RunConfig
from cosim.planners import make_planner
from cosim.safe_files import describe, open_own
from cosim.simulation import Simulation
from cosim.usage import check_writable, json_safe
from cosim.views.plot import plot_run
from cosim.views.replay import REPLAY_FILES, retarget_fcd_header, write_replay_files
from nnmpc.geometry import Polyline
from nnmpc.interface import RoadContext
from sumo_scenarios import build

log = logging.getLogger("cosim.run")


def prepare(config: RunConfig) -> Simulation:
    """Validate everything a user can get wrong before anything is written.

    Raises ``KeyError`` (unknown planner), ``ValueError`` / ``ScenarioError`` (bad scenario).
    """
    # the scenario first: a wrong lane is told at once, not after the planner's first compile
    files = build(config.scenario)
    log.info("scenario %s seed %d: %s", config.scenario.name, config.scenario.seed, files.net_file)
    if files.demand_files:
        _warn_if_no_early_demand(files.demand_files, config)
    planner = make_planner(config)
    log.info("planner %s (%s)", config.planner.name, type(planner).__name__)
    return Simulation(config, planner, files=files)


def _warn_if_no_early_demand(demand: tuple[Path, ...], config: RunConfig) -> None:
    """A warning when no vehicle of the brought routes files departs before the run's end,
    ``scenario.begin`` + ``sim.time_limit`` (demand from 15:00:00 in a run from 0 s gives the
    ego and the broken car alone)."""
    from xml.etree import ElementTree

    from sumo_scenarios.generator import first_departure

    end = config.scenario.begin + config.sim.time_limit
    try:
        first = min(first_departure(ElementTree.parse(path).getroot()) for path in demand)
    except (ElementTree.ParseError, OSError):
        return  # the build checked them; SUMO names what is wrong
    if first > end:
        log.warning(
            "cosim: warning: no vehicle of routes file %r departs before the run ends at %g s "
            "(scenario.begin + sim.time_limit; the first at %g s): the target lane will be "
            "empty; begin the run later (--begin %g)",
            config.scenario.routes_file, end, first, first + config.scenario.warmup,
        )  # fmt: skip


# What a run folder holds: the outputs of run_to_dir and the video ``cosim animate`` puts beside
RUN_FILES = frozenset(
    ("summary.json", "trajectories.parquet", "ego.parquet", "plans.parquet",
     "candidates.parquet", "road.json",
     "fcd.xml", "plot.png", "run.mp4", "run.gif", *REPLAY_FILES)
)  # fmt: skip


def is_run_file(rel: str) -> bool:
    """Whether ``rel`` (a path inside a folder, "/"-separated) is a file a run writes."""
    return rel in RUN_FILES


def foreign_entries(folder: Path, ours: Callable[[str], bool]) -> list[str]:
    """The paths inside ``folder`` (sorted, relative, "/"-separated) that are not ours: every
    symbolic link, special file and file for which ``ours`` is false, and every folder holding
    one of them (a folder is ours when ``ours(rel + "/")`` is true)."""
    foreign = []
    for entry in sorted(folder.iterdir()):
        rel = entry.relative_to(folder).as_posix()
        if entry.is_symlink():
            foreign.append(rel)
        elif entry.is_dir():
            if not ours(rel + "/"):
                foreign.append(rel + "/")
            else:
                inside = functools.partial(_within, rel, ours)
                foreign += [f"{rel}/{r}" for r in foreign_entries(entry, inside)]
        elif not (entry.is_file() and ours(rel)):
            foreign.append(rel)
    return foreign


def _within(folder: str, ours: Callable[[str], bool], rel: str) -> bool:
    return ours(f"{folder}/{rel}")


def check_out_dir(
    out: Path,
    marker: str | tuple[str, ...] = "summary.json",
    ours: Callable[[str], bool] | None = None,
) -> Path:
    """``out`` resolved, or ``ValueError`` if writing there could destroy something else.

    An existing folder is replaced only when it is empty or holds a previous output (one of the
    ``marker`` files) and, given ``ours`` (:func:`foreign_entries`), nothing else; never when it
    is the working folder or one of its parents.
    """
    markers = (marker,) if isinstance(marker, str) else marker
    check_writable(out)
    if Path(out).is_symlink():
        raise ValueError(f"--out {str(out)!r} is a symbolic link; give the folder itself")
    out = Path(out).resolve()
    cwd = Path.cwd().resolve()
    if out == cwd or out in cwd.parents:
        raise ValueError(f"--out {str(out)!r} is the working folder or one of its parents")
    if out.exists():
        if not out.is_dir():
            raise ValueError(f"--out {str(out)!r} exists and is not a folder")
        if any(out.iterdir()) and not any((out / m).is_file() for m in markers):
            raise ValueError(f"--out {str(out)!r} exists and holds no previous {markers[0]}")
        foreign = foreign_entries(out, ours) if ours else []
        if foreign:
            more = f" and {len(foreign) - 3} more" if len(foreign) > 3 else ""
            raise ValueError(
                f"--out {str(out)!r} holds what cosim did not write ({', '.join(foreign[:3])}"
                f"{more}); nothing was replaced: choose another folder"
            )
    return out


@contextlib.contextmanager
def _claimed(out: Path) -> Iterator[None]:
    """Hold ``.<name>.lock`` beside ``out`` while writing it: a second writer of the same
    ``out`` gets ``ValueError`` instead of one result silently replacing the other."""
    path = out.parent / f".{out.name}.lock"
    try:
        fh = open_own(path, "lock")
    except OSError as exc:
        raise ValueError(describe(exc, path)) from None
    with fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
            # the file may have been unlinked by the last holder between our open and flock
            if os.stat(path, follow_symlinks=False).st_ino != os.fstat(fh.fileno()).st_ino:
                raise BlockingIOError
        except (BlockingIOError, FileNotFoundError):
            raise ValueError(
                f"--out {str(out)!r} is being written by another cosim run; wait for it or "
                "choose another folder"
            ) from None
        try:
            yield
        finally:
            with contextlib.suppress(OSError):
                path.unlink()


@contextlib.contextmanager
def atomic_dir(
    out: Path, marker: str = "summary.json", ours: Callable[[str], bool] = is_run_file
) -> Iterator[Path]:
    """Yield a hidden sibling of ``out`` to write into; it replaces ``out`` on success.

    On any exception the sibling and the parent folders created for it are removed, so that
    nothing half-written is left behind.  ``out`` is checked by :func:`check_out_dir` before
    and again, under the claim of :func:`_claimed`, when it is replaced.
    """
    out = check_out_dir(out, marker, ours)
    created = [p for p in (out.parent, *out.parent.parents) if not p.exists()]
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.parent / f".{out.name}.tmp-{os.getpid()}"
    try:
        with _claimed(out):
            _drop_stale_siblings(out)
            if tmp.is_symlink():
                tmp.unlink()
            shutil.rmtree(tmp, ignore_errors=True)
            tmp.mkdir()
            yield tmp
            if out.exists():
                check_out_dir(out, marker, ours)  # nothing of another's arrived meanwhile
                shutil.rmtree(out)
            tmp.rename(out)
    except BaseException:
        if not tmp.is_symlink():
            shutil.rmtree(tmp, ignore_errors=True)
        for folder in created:  # innermost first
            try:
                folder.rmdir()
            except OSError:
                break
        raise


def raise_if_refused(sim: Simulation) -> None:
    """``SumoRefused`` (a ``ValueError``) with the first line of the reason when the run never
    started (SUMO refused it, or the scenario's vehicles could not be inserted): bad input, not
    a result to keep."""
    if sim.context is None and sim.outcome == "error":
        raise SumoRefused(sim.referee.detail.splitlines()[0])


def _drop_stale_siblings(out: Path) -> None:
    """Remove the hidden siblings ``.NAME.tmp-PID`` of ``out`` that a run killed outright (its
    process gone) left behind; a live run's is left alone."""
    for stale in out.parent.glob(f".{out.name}.tmp-*"):
        pid = stale.name.rsplit("-", 1)[-1]
        if not pid.isdigit() or int(pid) == os.getpid() or _alive(int(pid)):
            continue
        if stale.is_symlink() or not stale.is_dir():
            stale.unlink(missing_ok=True)
        else:
            shutil.rmtree(stale, ignore_errors=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    return True


def run_to_dir(config: RunConfig, out: Path, progress: bool = False) -> dict:
    """Run ``config``; write summary.json, trajectories.parquet, ego.parquet, plans.parquet,
    road.json, fcd.xml with what sumo-gui needs to replay it (``cosim.views.replay``), plot.png.
    ``progress``: a progress line of the simulated time on
    stderr."""
    sim = prepare(config)
    with atomic_dir(out) as tmp:
        if config.sim.fcd_output:
            sim.bridge.fcd_file = tmp / "fcd.xml"
        bar = tqdm(
            total=config.sim.time_limit, disable=not progress,
            bar_format="{l_bar}{bar}| {n:.0f}/{total:.0f} s simulated [{elapsed}]",
        )  # fmt: skip
        try:
            wall = sim.run_captured(lambda t: bar.update(t - bar.n))
        finally:
            bar.update(max(0.0, sim.steps * sim.dt - bar.n))  # the last part-second
            if sim.outcome is not None:  # ended before the time limit: the bar ends full
                bar.total = max(bar.n, 1e-9)
                bar.set_description(sim.outcome)
            bar.close()
        raise_if_refused(sim)
        summary = sim.summary(wall)  # a failed run still fills the folder
        log.info("%s after %.1f s simulated, %.1f s wall", summary["outcome"], sim.t, wall)
        traj = sim.recorder.trajectories()
        traj.to_parquet(tmp / "trajectories.parquet", index=False)
        sim.recorder.ego_log().to_parquet(tmp / "ego.parquet", index=False)
        sim.recorder.plans_log().to_parquet(tmp / "plans.parquet", index=False)
        sim.recorder.candidates_log().to_parquet(tmp / "candidates.parquet", index=False)
        if sim.context is not None:
            (tmp / "road.json").write_text(json.dumps(road_to_json(sim.context)))
        if config.sim.fcd_output:
            # SUMO's end: its clock after the last step (the run's t counts from its begin)
            end = sim.t + config.sim.step_length + config.scenario.begin
            write_replay_files(
                tmp,
                sim.files.net_file,
                sim.files.route_file,
                config.sim.step_length,
                end,
                config.scenario.warmup_begin,
            )
            retarget_fcd_header(tmp / "fcd.xml", tmp, Path(out).resolve())
        if len(traj) and sim.context is not None:
            plot_run(traj, sim.context, summary, tmp / "plot.png", sim.recorder.ego_log())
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
