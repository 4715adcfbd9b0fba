"""Top-down picture of a run: lanes, traffic at the end, the ego's path, the outcome; the map
turned so that the road runs left to right at the dead end (:func:`road_view`)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless: never open a window
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.patches import Patch, Polygon  # noqa: E402

from nnmpc.geometry import box_corners  # noqa: E402
from nnmpc.interface import RoadContext  # noqa: E402

OUTCOME_COLOURS = {
    "success": "tab:green",
    "collision": "tab:red",
    "timeout": "tab:orange",
    "error": "black",
}


def road_view(road: RoadContext):
    """The map turned so that the road runs left to right at the dead end: ``f(xy)`` (n, 2)
    -> (n, 2) [m], the rotation by -``road_heading`` about the dead end (which goes to 0).  A
    road running north, or any other way, then reads as a generated one does."""
    c, s = np.cos(road.road_heading), np.sin(road.road_heading)
    turn = np.array([[c, -s], [s, c]])  # row vectors times this rotate by -heading

    def view(xy: np.ndarray) -> np.ndarray:
        return (np.asarray(xy, dtype=float).reshape(-1, 2) - road.dead_end) @ turn

    return view


def draw_road(ax, road: RoadContext, view=None) -> None:
    """The lanes as strips of the lane width: the source lane red, the target lane blue;
    ``view`` maps map points (n, 2) to the drawing's (identity if None)."""
    half_w = road.lane_width / 2.0
    view = view or (lambda xy: xy)
    for k, lane in enumerate(road.lanes):
        pts = lane.resample(2.0)
        tangent = np.gradient(pts, axis=0)
        normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
        normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-9)
        colour = "#f4d6d6" if k == road.source else ("#d6e6f4" if k == road.target else "#eeeeee")
        outline = np.vstack([pts + half_w * normal, (pts - half_w * normal)[::-1]])
        ax.add_patch(
            Polygon(view(outline), closed=True, facecolor=colour, edgecolor="grey", lw=0.6)
        )


def _frame(ax, pts: np.ndarray, margin: float = 12.0, aspect: float = 3.2) -> None:
    """Limits that show ``pts`` (n, 2) [m] with ``margin``, widened to the drawing area's
    ``aspect`` (width / height), at equal scale."""
    lo, hi = pts.min(axis=0) - margin, pts.max(axis=0) + margin
    centre, half = (lo + hi) / 2.0, (hi - lo) / 2.0
    half = np.maximum(half, [half[1] * aspect, half[0] / aspect])
    ax.set_xlim(centre[0] - half[0], centre[0] + half[0])
    ax.set_ylim(centre[1] - half[1], centre[1] + half[1])
    ax.set_aspect("equal")


def plot_run(
    traj: pd.DataFrame, road: RoadContext, summary: dict, path: Path,
    ego: pd.DataFrame | None = None,
) -> None:  # fmt: skip
    """Write ``path`` (PNG): the road from above with the ego's true path coloured by time and
    the traffic at the end; below, the ego's speed and lateral offset over time with the times
    a driver yielded to it shaded (from ``ego``, the run's ``ego.parquet``), and the outcome."""
    fig = plt.figure(figsize=(12, 7.5), dpi=110)
    grid = fig.add_gridspec(3, 1, height_ratios=[2.2, 1, 1], hspace=0.45)
    ax = fig.add_subplot(grid[0])
    view = road_view(road)
    draw_road(ax, road, view)
    me = traj[traj["is_ego"]]
    path_xy = view(me[["x", "y"]].to_numpy())
    sc = ax.scatter(path_xy[:, 0], path_xy[:, 1], c=me["t"], s=2, cmap="viridis", zorder=3)
    fig.colorbar(sc, ax=ax, label="t [s]", fraction=0.03)
    last = traj[traj["t"] == traj["t"].max()]
    corners = box_corners(last["x"], last["y"], last["heading"], last["length"], last["width"])
    for vid, poly in zip(last["vehicle_id"], corners, strict=True):
        colour = "tab:green" if vid == "ego" else ("black" if vid == "broken" else "tab:blue")
        ax.add_patch(Polygon(view(poly), closed=True, facecolor=colour, alpha=0.8, zorder=4))
    goal = view(road.goal)[0]  # (and the dead end at 0)
    ax.plot(*goal, marker="*", ms=14, color="gold", mec="k", zorder=5, label="goal")
    ax.plot(0.0, 0.0, marker="x", ms=10, color="k", zorder=5, label="dead end")
    legend = [
        Patch(facecolor="#f4d6d6", edgecolor="grey", label="source lane (closed)"),
        Patch(facecolor="#d6e6f4", edgecolor="grey", label="target lane"),
        Patch(facecolor="tab:green", label="ego (at the end)"),
        Patch(facecolor="tab:blue", label="traffic (at the end)"),
        Patch(facecolor="black", label="broken car"),
    ]
    _frame(ax, np.vstack([path_xy, goal[None], np.zeros((1, 2))]))
    outcome = summary.get("outcome", "?")
    title = f"{summary.get('scenario')} / {summary.get('planner')} / seed {summary.get('seed')}"
    title += f": {outcome}"
    if summary.get("completion_time_s") is not None:
        title += f" in {summary['completion_time_s']:.1f} s"
    if summary.get("time_to_merge_s") is not None:
        title += f" (merged at {summary['time_to_merge_s']:.1f} s)"
    if summary.get("collided_with"):
        title += f" with {', '.join(summary['collided_with'])}"
    ax.set_title(title, color=OUTCOME_COLOURS.get(outcome, "black"))
    heading = np.degrees(road.road_heading) % 360.0
    ax.set_xlabel(f"along the road at the dead end [m] (map heading {heading:.0f} deg, "
                  "counter-clockwise from east)")  # fmt: skip
    ax.set_ylabel("across [m]")
    handles, _ = ax.get_legend_handles_labels()
    ax.legend(handles=[*handles, *legend], loc="upper left", fontsize=7, ncol=2)
    ax_v = fig.add_subplot(grid[1])
    ax_d = fig.add_subplot(grid[2], sharex=ax_v)
    ax_v.plot(me["t"], me["speed"], color="tab:green", label="ego speed (true)")
    _, d = road.road_frame(me[["x", "y"]].to_numpy())
    ax_d.plot(me["t"], d, color="tab:green", label="ego lateral offset (true)")
    half_w = road.lane_width / 2.0
    for y, label in ((half_w, "lane boundary"), (road.target_offset(), "target lane centre")):
        ax_d.axhline(y, color="grey", ls="--" if label == "lane boundary" else ":", lw=0.8,
                     label=label)  # fmt: skip
    if ego is not None and "yielding_drivers" in ego:
        yielding = ego["yielding_drivers"].to_numpy() > 0
        for axis in (ax_v, ax_d):
            axis.fill_between(ego["t"], 0, 1, where=yielding, step="mid", color="gold",
                              alpha=0.3, transform=axis.get_xaxis_transform(),
                              label="a driver yields to the ego")  # fmt: skip
    merge = summary.get("time_to_merge_s")
    for axis in (ax_v, ax_d):
        if merge is not None:
            axis.axvline(merge, color="tab:purple", lw=1, label="merge")
        axis.grid(alpha=0.3)
        axis.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax_v.set_ylabel("speed [m/s]")
    ax_d.set_ylabel("d towards the\ntarget lane [m]")
    ax_d.set_xlabel("t [s]")
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)
