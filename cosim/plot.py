"""Top-down picture of a run: lanes, traffic at the end, the ego's path, the outcome."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless: never open a window
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402

from nnmpc.geometry import box_corners  # noqa: E402
from nnmpc.interface import RoadContext  # noqa: E402

OUTCOME_COLOURS = {
    "success": "tab:green",
    "collision": "tab:red",
    "timeout": "tab:orange",
    "error": "black",
}


def draw_road(ax, road: RoadContext) -> None:
    """The lanes as strips of the lane width: the source lane red, the target lane blue."""
    half_w = road.lane_width / 2.0
    for k, lane in enumerate(road.lanes):
        pts = lane.resample(2.0)
        tangent = np.gradient(pts, axis=0)
        normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
        normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-9)
        colour = "#f4d6d6" if k == road.source else ("#d6e6f4" if k == road.target else "#eeeeee")
        outline = np.vstack([pts + half_w * normal, (pts - half_w * normal)[::-1]])
        ax.add_patch(Polygon(outline, closed=True, facecolor=colour, edgecolor="grey", lw=0.6))


def plot_run(traj: pd.DataFrame, road: RoadContext, summary: dict, path: Path) -> None:
    """Write ``path`` (PNG): road, the ego's true path coloured by time, final traffic boxes."""
    fig, ax = plt.subplots(figsize=(12, 4.5), dpi=110)
    draw_road(ax, road)
    ego = traj[traj["is_ego"]]
    sc = ax.scatter(ego["x"], ego["y"], c=ego["t"], s=2, cmap="viridis", zorder=3)
    fig.colorbar(sc, ax=ax, label="t [s]", fraction=0.03)
    last = traj[traj["t"] == traj["t"].max()]
    corners = box_corners(last["x"], last["y"], last["heading"], last["length"], last["width"])
    for vid, poly in zip(last["vehicle_id"], corners, strict=True):
        colour = "tab:green" if vid == "ego" else ("black" if vid == "broken" else "tab:blue")
        ax.add_patch(Polygon(poly, closed=True, facecolor=colour, alpha=0.8, zorder=4))
    ax.plot(*road.goal, marker="*", ms=14, color="gold", mec="k", zorder=5, label="goal")
    ax.plot(*road.dead_end, marker="x", ms=10, color="k", zorder=5, label="dead end")
    # Frame the ego's path and the goal with a margin, widened to the axes' aspect ratio.
    pts = np.vstack([ego[["x", "y"]].to_numpy(), road.goal[None], road.dead_end[None]])
    lo, hi = pts.min(axis=0) - 15.0, pts.max(axis=0) + 15.0
    centre, half = (lo + hi) / 2.0, (hi - lo) / 2.0
    aspect = 2.6  # width / height of the drawing area
    half = np.maximum(half, [half[1] * aspect, half[0] / aspect])
    ax.set_xlim(centre[0] - half[0], centre[0] + half[0])
    ax.set_ylim(centre[1] - half[1], centre[1] + half[1])
    ax.set_aspect("equal")
    outcome = summary.get("outcome", "?")
    title = f"{summary.get('scenario')} / {summary.get('planner')} / seed {summary.get('seed')}"
    title += f": {outcome}"
    if summary.get("completion_time_s") is not None:
        title += f" in {summary['completion_time_s']:.1f} s"
    if summary.get("collided_with"):
        title += f" with {', '.join(summary['collided_with'])}"
    ax.set_title(title, color=OUTCOME_COLOURS.get(outcome, "black"))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
