"""``cosim animate RUN_DIR [--out FILE]``: a video of a run, about real time.

From the run folder (``trajectories.parquet``, ``ego.parquet``, ``road.json``, ``summary.json``
and, for planners that have one, ``plans.parquet``): the road and its lanes, every vehicle as
its box (the ego green, the broken car black, traffic blue, drivers yielding to the ego gold),
the ego's applied plan and its intention, and the time, in a window that follows the ego.  MP4
through matplotlib's ffmpeg writer with the binary of the ``imageio-ffmpeg`` package; a GIF
(Pillow) where no encoder is found or the file name asks for one.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib import animation  # noqa: E402
from matplotlib.patches import Patch, Polygon  # noqa: E402
from tqdm import tqdm  # noqa: E402

from cosim.runner import road_from_json  # noqa: E402
from cosim.views.plot import OUTCOME_COLOURS, draw_road, road_view  # noqa: E402
from nnmpc.geometry import box_corners  # noqa: E402
from nnmpc.interface import RoadContext  # noqa: E402
from nnmpc.safe_write import save_figure_as  # noqa: E402
from sumo_scenarios import BROKEN_ID, EGO_ID  # noqa: E402

FPS = 10  # frames per simulated second: real time at the default 0.05 s step, every 2nd step
HALF_WINDOW = 30.0  # [m] shown ahead of and behind the ego
NEEDED = ("summary.json", "trajectories.parquet", "ego.parquet", "road.json")


def _ffmpeg() -> str | None:
    try:
        import imageio_ffmpeg

        return imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError):
        return None


class Scene:
    """A figure of the road from above, redrawn for one instant after another: every vehicle as
    its box (the ego green, the broken car black, drivers yielding to the ego gold, traffic
    blue), the ego's plan as a dashed line, a label, and a window of +-``HALF_WINDOW`` m that
    follows the ego.  Used by :func:`animate` and by the Gymnasium environment's ``render``."""

    def __init__(self, road: RoadContext, title: str, title_colour: str = "black") -> None:
        self.fig, self.ax = plt.subplots(figsize=(10, 3.6), dpi=100)
        ax = self.ax
        # the map turned so that the road runs left to right at the dead end (as plot.png)
        self.view, self.heading = road_view(road), road.road_heading
        draw_road(ax, road, self.view)
        ax.set_aspect("equal")
        ax.set_xlabel("along the road at the dead end [m]")
        ax.set_ylabel("across [m]")
        (goal,) = ax.plot(*self.view(road.goal)[0], marker="*", ms=12, color="gold", mec="k",
                          zorder=6, ls="none", label="goal")  # fmt: skip
        ax.set_title(title, color=title_colour)
        (self.plan_line,) = ax.plot([], [], "--", color="tab:green", lw=1.5, zorder=7,
                                    label="the ego's plan")  # fmt: skip
        ax.legend(handles=[
            Patch(facecolor="tab:green", label="ego"), Patch(facecolor="tab:blue", label="traffic"),
            Patch(facecolor="gold", label="yielding to the ego"),
            Patch(facecolor="black", label="broken car"), goal, self.plan_line,
        ], loc="upper left", fontsize=7, ncol=6)  # fmt: skip
        self.label = ax.text(0.99, 0.04, "", transform=ax.transAxes, ha="right", fontsize=9)
        self.lanes = [(road.lanes[road.source], "source lane (closed)"),
                      (road.lanes[road.target], "target lane")]  # fmt: skip
        self.lane_labels = [ax.text(0, 0, name, fontsize=7, color="0.3", va="center", zorder=8,
                                    bbox={"fc": "white", "alpha": 0.6, "lw": 0, "pad": 1})
                            for _, name in self.lanes]  # fmt: skip
        self.boxes: list[Polygon] = []
        ys = np.concatenate([self.view(lane.points)[:, 1] for lane in road.lanes])
        self.y_mid = (ys.min() + ys.max()) / 2
        self.y_half = max((ys.max() - ys.min()) / 2 + road.lane_width + 2, HALF_WINDOW / 4)
        self.follow_y = self.y_half > HALF_WINDOW / 2  # a road that bends away: follow the ego
        if self.follow_y:
            self.y_half = HALF_WINDOW / 3

    def draw(
        self, ids: list[str], poses: np.ndarray, yielding: set[str],
        plan_xy: np.ndarray | None, label: str,
    ) -> list:  # fmt: skip
        """Vehicles ``ids`` with ``poses`` (n, 5): centre x, y [m], heading [rad], length,
        width [m]; the ego's plan ``plan_xy`` (m, 2) [m] or None.  Returns the artists."""
        for patch in self.boxes:
            patch.remove()
        self.boxes.clear()
        xy = self.view(poses[:, :2])
        corners = box_corners(xy[:, 0], xy[:, 1], poses[:, 2] - self.heading, poses[:, 3],
                              poses[:, 4])  # fmt: skip
        for vid, poly in zip(ids, corners, strict=True):
            colour = ("tab:green" if vid == EGO_ID else "black" if vid == BROKEN_ID
                      else "gold" if vid in yielding else "tab:blue")  # fmt: skip
            patch = Polygon(poly, closed=True, facecolor=colour, zorder=5)
            self.boxes.append(self.ax.add_patch(patch))
        if plan_xy is not None:
            plan = self.view(plan_xy)
            self.plan_line.set_data(plan[:, 0], plan[:, 1])
        if EGO_ID in ids:
            i = ids.index(EGO_ID)
            x0, y0 = xy[i]
            y_mid = y0 if self.follow_y else self.y_mid
            self.ax.set_xlim(x0 - HALF_WINDOW, x0 + HALF_WINDOW)
            self.ax.set_ylim(y_mid - self.y_half, y_mid + self.y_half)
            for (lane, _), text in zip(self.lanes, self.lane_labels, strict=True):
                s, _ = lane.project(poses[i, :2][None])  # the lane's name, behind the ego
                text.set_position(self.view(lane.point_at(s - 0.8 * HALF_WINDOW))[0])
        self.label.set_text(label)
        return [*self.boxes, self.plan_line, self.label, *self.lane_labels]

    def image(self) -> np.ndarray:
        """The figure as an RGB array (H, W, 3) of uint8."""
        self.fig.canvas.draw()
        return np.asarray(self.fig.canvas.buffer_rgba())[..., :3].copy()


def animate(folder: Path, out: Path | None = None, fps: int = FPS, at: float | None = None) -> Path:
    """Write the video of run ``folder`` to ``out`` (default ``folder / "run.mp4"``, or
    ``run.gif`` without an encoder) and return its path; an ``out`` ending in .png gets the
    one frame nearest ``at`` [s] (default: the middle of the run).  ``ValueError`` for a folder
    that is not a run or an output name that is not .mp4, .gif or .png."""
    folder = Path(folder)
    missing = [n for n in NEEDED if not (folder / n).is_file()]
    if not folder.is_dir() or missing:
        raise ValueError(f"{str(folder)!r} is not a cosim run folder: no {', '.join(missing)}")
    ffmpeg = _ffmpeg()
    if out is None:
        out = folder / ("run.mp4" if ffmpeg else "run.gif")
    out = Path(out)
    if out.suffix not in (".mp4", ".gif", ".png"):
        raise ValueError(f"--out {str(out)!r}: the video is an .mp4 or a .gif (a frame: .png)")
    if out.suffix == ".mp4" and not ffmpeg:
        raise ValueError("no ffmpeg for an .mp4 (install imageio-ffmpeg); ask for a .gif")
    summary = json.loads((folder / "summary.json").read_text())
    traj = pd.read_parquet(folder / "trajectories.parquet")
    ego_log = pd.read_parquet(folder / "ego.parquet")
    road = road_from_json(json.loads((folder / "road.json").read_text()))
    applied = None
    if (folder / "plans.parquet").is_file():
        plans = pd.read_parquet(folder / "plans.parquet")
        applied = plans[(plans["kind"] == "ego") & plans["applied"]] if len(plans) else None
    times = np.sort(traj["t"].unique())
    dt = float(np.median(np.diff(times))) if len(times) > 1 else 1.0
    by_t = dict(tuple(traj.groupby("t")))
    yielding = dict(zip(ego_log["t"].round(6), ego_log.get("yielding_ids", ""), strict=False))

    outcome = summary.get("outcome", "?")
    scene = Scene(
        road,
        f"{summary.get('scenario')} / {summary.get('planner')} / seed {summary.get('seed')}: "
        f"{outcome}",
        OUTCOME_COLOURS.get(outcome, "black"),
    )

    def draw(t: float):
        now = by_t[t]
        gold = set(filter(None, str(yielding.get(round(t, 6), "") or "").split(",")))
        plan_xy, intention = None, ""
        if applied is not None:
            past = applied[applied["t"] <= t + 1e-9]
            if len(past):
                plan = past[past["t"] == past["t"].max()].sort_values("step")
                plan_xy, intention = plan[["x", "y"]].to_numpy(), plan["candidate"].iloc[0]
        return scene.draw(
            list(now["vehicle_id"]), now[["x", "y", "heading", "length", "width"]].to_numpy(),
            gold, plan_xy, f"t = {t:5.1f} s" + (f", {intention}" if intention else ""),
        )  # fmt: skip

    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp{out.suffix}")
    tmp.unlink(missing_ok=True)  # a stale one, or a link planted there: removed, not followed
    try:
        if out.suffix == ".png":
            when = times[len(times) // 2] if at is None else at
            draw(times[np.argmin(np.abs(times - when))])
            save_figure_as(scene.fig, out, bbox_inches="tight")
        else:
            if out.suffix == ".mp4":
                matplotlib.rcParams["animation.ffmpeg_path"] = ffmpeg
                writer = animation.FFMpegWriter(fps=fps, bitrate=1800)
            else:
                writer = animation.PillowWriter(fps=fps)
            frames = times[:: max(1, int(round(1.0 / (fps * dt))))]  # about real time
            # minutes for a long run: a progress bar over the frames
            with tqdm(total=len(frames), unit="frame", desc=f"animating {out.name}",
                      file=sys.stderr) as bar:  # fmt: skip
                animation.FuncAnimation(scene.fig, draw, frames=frames, blit=False).save(
                    tmp, writer=writer, progress_callback=lambda i, n: bar.update(1)
                )
            tmp.replace(out)  # over a link at ``out``, never through it
    finally:
        tmp.unlink(missing_ok=True)
        plt.close(scene.fig)
    return out
