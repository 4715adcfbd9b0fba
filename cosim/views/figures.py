"""``cosim figures RUN_DIR``: the paper's figures of one run, from its output folder.

Reads ``summary.json``, ``trajectories.parquet``, ``ego.parquet``, ``plans.parquet`` and
``road.json`` (``cosim run`` writes them all) and writes four PNGs:

- ``prediction_error.png`` (paper Fig. 9): the error of the predictor's one-step-ahead centres
  against the true ones dt later, split along and across each vehicle's true heading, per
  planning step (mean and largest over the predicted vehicles); below, the real-time error the
  planner measured against its own estimates and adds to its safety margin;
- ``predictions.png`` (Fig. 10): at one planning step during the merge, every predicted
  vehicle's centres over the horizon against where it really went, and the ego's plan against
  what it drove;
- ``planned_vs_executed.png`` (Fig. 13): the plan applied at every planning step against the
  path driven, in the road frame (s along the source lane, 0 at the dead end; d towards the
  target lane), and the planned against the driven speed;
- ``candidates.png``: the candidate set of that planning step, feasible and rejected, the one
  applied, the vehicles then and their predictions.

The planning step is ``--at`` [s], else the last one at least 1 s before the merge (the last
step of the run if the ego never merged).
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402

from cosim.runner import road_from_json  # noqa: E402
from cosim.views.plot import draw_road  # noqa: E402
from nnmpc.geometry import box_corners  # noqa: E402
from nnmpc.interface import RoadContext  # noqa: E402
from nnmpc.safe_write import save_figure_as  # noqa: E402

RUN_FILES = ("summary.json", "trajectories.parquet", "ego.parquet", "plans.parquet", "road.json")
FIGURES = ("prediction_error.png", "predictions.png", "planned_vs_executed.png", "candidates.png")
LEAD_S = 1.0  # [s] the default planning step is this long before the merge


class Run:
    """The outputs of one ``cosim run`` folder; ``ValueError`` naming what is missing."""

    def __init__(self, folder: Path) -> None:
        folder = Path(folder)
        if not folder.is_dir():
            raise ValueError(f"run folder {str(folder)!r} does not exist")
        missing = [name for name in RUN_FILES if not (folder / name).is_file()]
        if missing:
            raise ValueError(
                f"{str(folder)!r} is not a cosim run folder with plans: no {', '.join(missing)}"
            )
        self.folder = folder
        self.summary = json.loads((folder / "summary.json").read_text())
        self.traj = pd.read_parquet(folder / "trajectories.parquet")
        self.ego = pd.read_parquet(folder / "ego.parquet")
        self.plans = pd.read_parquet(folder / "plans.parquet")
        self.road: RoadContext = road_from_json(json.loads((folder / "road.json").read_text()))
        if self.plans.empty:
            raise ValueError(
                f"{str(folder)!r} holds no planning records (planner "
                f"{self.summary.get('planner')!r} has none; use nnmpc or a baseline)"
            )
        self.plan_times = np.sort(self.plans["t"].unique())

    def step_at(self, at: float | None) -> float:
        """The planning time nearest ``at`` [s], or the default (module docstring)."""
        if at is None:
            merge = self.summary.get("time_to_merge_s")
            if merge is None:
                return float(self.plan_times[-1])
            before = self.plan_times[self.plan_times <= merge - LEAD_S]
            return float(before[-1] if len(before) else self.plan_times[0])
        lo, hi = self.plan_times[0], self.plan_times[-1]
        if not lo - 1e-9 <= at <= hi + 1e-9:
            raise ValueError(f"--at {at:g} s is outside the run's planning steps ({lo:g}-{hi:g} s)")
        return float(self.plan_times[np.argmin(np.abs(self.plan_times - at))])

    def truth(self, vid: str, times: np.ndarray) -> np.ndarray:
        """True centres (n, 2) of vehicle ``vid`` at ``times`` (NaN where it was not there)."""
        v = self.traj[self.traj["vehicle_id"] == vid]
        out = np.full((len(times), 2), np.nan)
        if v.empty:
            return out
        t = v["t"].to_numpy()
        k = np.clip(np.searchsorted(t, times - 1e-6), 0, len(t) - 1)
        hit = np.abs(t[k] - times) < 1e-6
        out[hit] = v[["x", "y"]].to_numpy()[k[hit]]
        return out


def one_step_errors(run: Run) -> pd.DataFrame:
    """Per planning time ``t`` and predicted vehicle: the one-step prediction's error against
    the true centre dt later, ``along`` / ``across`` the vehicle's true heading then [m]."""
    pred = run.plans[(run.plans["kind"] == "prediction") & (run.plans["step"] == 1)]
    traj = run.traj.assign(key=lambda d: d["vehicle_id"] + "@" + d["t"].round(3).astype(str))
    truth = traj.set_index("key")[["x", "y", "heading"]]
    when = (pred["t"] + pred["step_dt"]).round(3).astype(str)
    keys = pred["vehicle_id"] + "@" + when
    found = keys.isin(truth.index)
    pred, keys = pred[found.to_numpy()], keys[found]
    true = truth.loc[keys.to_numpy()]
    ex = pred["x"].to_numpy() - true["x"].to_numpy()
    ey = pred["y"].to_numpy() - true["y"].to_numpy()
    c, s = np.cos(true["heading"].to_numpy()), np.sin(true["heading"].to_numpy())
    return pd.DataFrame(
        {"t": pred["t"].to_numpy(), "vehicle_id": pred["vehicle_id"].to_numpy(),
         "along": c * ex + s * ey, "across": -s * ex + c * ey}
    )  # fmt: skip


def prediction_error_figure(run: Run, path: Path) -> None:
    err = one_step_errors(run)
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(9, 6), dpi=110, sharex=True)
    if len(err):
        g = err.assign(along=err["along"].abs(), across=err["across"].abs()).groupby("t")
        mean, worst = g[["along", "across"]].mean(), g[["along", "across"]].max()
        for col, colour in (("along", "tab:blue"), ("across", "tab:orange")):
            ax.plot(mean.index, mean[col], color=colour, label=f"{col} heading: mean")
            ax.plot(worst.index, worst[col], color=colour, lw=0.6, ls=":", label=f"{col}: max")
        ax.set_title(
            f"one-step prediction error against the truth: mean |along| "
            f"{err['along'].abs().mean():.2f} m, |across| {err['across'].abs().mean():.2f} m, "
            f"Euclidean {np.hypot(err['along'], err['across']).mean():.2f} m"
        )
    ax.set_ylabel("|error| [m]")
    ax.legend(fontsize=8, ncol=2)
    for col, colour, label in (
        ("diag_pred_error_lng_m", "tab:blue", "along (added to eps_lng)"),
        ("diag_pred_error_lat_m", "tab:orange", "across (added to eps_lat)"),
    ):
        if col in run.ego:
            rows = run.ego[run.ego[col].notna()]
            ax2.plot(rows["t"], rows[col], color=colour, label=label)
    ax2.set_title("the planner's real-time error (mean over its window, largest vehicle)")
    ax2.set_xlabel("t [s]")
    ax2.set_ylabel("[m]")
    ax2.legend(fontsize=8)
    fig.tight_layout()
    save_figure_as(fig, path)
    plt.close(fig)


def _frame_axes(ax, pts: np.ndarray, margin: tuple[float, float] = (20.0, 5.0)) -> None:
    """Frame ``pts`` (n, 2) with ``margin`` [m] in x and y, at equal scales."""
    lo = np.nanmin(pts, axis=0) - np.asarray(margin)
    hi = np.nanmax(pts, axis=0) + np.asarray(margin)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")


def _finish_xy(fig, ax, path: Path, title: str) -> None:
    """Title, x / y labels and legend of a top-down figure; save it to ``path``."""
    ax.set_title(title)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    save_figure_as(fig, path)
    plt.close(fig)


def _vehicles_at(run: Run, t: float) -> pd.DataFrame:
    times = run.traj["t"].to_numpy()
    nearest = times[np.argmin(np.abs(times - t))]
    return run.traj[run.traj["t"] == nearest]


def _draw_boxes(ax, vehicles: pd.DataFrame, alpha: float = 0.6) -> None:
    corners = box_corners(
        vehicles["x"], vehicles["y"], vehicles["heading"], vehicles["length"], vehicles["width"]
    )
    for vid, poly in zip(vehicles["vehicle_id"], corners, strict=True):
        colour = "tab:green" if vid == "ego" else ("black" if vid == "broken" else "tab:blue")
        ax.add_patch(Polygon(poly, closed=True, facecolor=colour, alpha=alpha, zorder=4))


def predictions_figure(run: Run, t: float, path: Path) -> None:
    at = run.plans[run.plans["t"] == t]
    pred = at[at["kind"] == "prediction"]
    ego = at[(at["kind"] == "ego") & at["applied"]].sort_values("step")
    dt = float(at["step_dt"].iloc[0])
    n = int(ego["step"].max())
    times = t + dt * np.arange(n + 1)
    fig, ax = plt.subplots(figsize=(11, 4.5), dpi=110)
    draw_road(ax, run.road)
    _draw_boxes(ax, _vehicles_at(run, t), alpha=0.35)
    for k, (vid, g) in enumerate(pred.groupby("vehicle_id", sort=False)):
        g = g.sort_values("step")
        true = run.truth(vid, times)
        first = k == 0
        ax.plot(true[:, 0], true[:, 1], "k.-", lw=1, ms=4, label="true" if first else None)
        xy = np.vstack([true[:1], g[["x", "y"]].to_numpy()])
        ax.plot(xy[:, 0], xy[:, 1], "o--", color="tab:red", lw=1, ms=3,
                label="predicted" if first else None)  # fmt: skip
    ego_true = run.truth("ego", times)
    ax.plot(ego["x"], ego["y"], "s--", color="tab:green", ms=3, label="ego: planned")
    ax.plot(ego_true[:, 0], ego_true[:, 1], "g.-", lw=1.5, label="ego: driven")
    _frame_axes(ax, np.vstack([ego[["x", "y"]].to_numpy(), ego_true]))  # around the ego
    predictor = run.summary.get("config", {}).get("planner", {}).get("predictor", "")
    _finish_xy(
        fig, ax, path, f"{predictor} predictions at t = {t:.1f} s over {n * dt:.1f} s "
        f"({ego['candidate'].iloc[0]} applied)",
    )  # fmt: skip


def planned_vs_executed_figure(run: Run, path: Path, every: int = 5) -> None:
    applied = run.plans[(run.plans["kind"] == "ego") & run.plans["applied"]]
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(10, 6.5), dpi=110)
    times = run.plan_times[::every]
    cmap = plt.get_cmap("viridis")
    t_end = max(float(run.plan_times[-1]), 1e-9)
    for t in times:
        g = applied[applied["t"] == t].sort_values("step")
        s, d = run.road.road_frame(g[["x", "y"]].to_numpy())
        colour = cmap(t / t_end)
        ax.plot(s, d, color=colour, lw=0.9, alpha=0.8)
        ax2.plot(t + g["step"] * g["step_dt"], g["speed"], color=colour, lw=0.9, alpha=0.8)
    s, d = run.road.road_frame(run.ego[["x_true", "y_true"]].to_numpy())
    ax.plot(s, d, "k", lw=2, label="driven (true)")
    half = run.road.lane_width / 2
    offset = run.road.target_offset()
    for y in (-half, half, offset - half, offset + half):
        ax.axhline(y, color="grey", lw=0.6, ls="--")
    ax.axvline(0.0, color="k", lw=0.8, ls=":")
    ax.set_xlabel("s along the source lane [m] (0: dead end)")
    ax.set_ylabel("d towards the target lane [m]")
    ax.set_title(
        f"the plan applied every {every} planning steps (colour: time) and the path driven"
    )
    ax.legend(fontsize=8, loc="upper left")
    ax2.plot(run.ego["t"], run.ego["speed_true"], "k", lw=2, label="driven (true)")
    ax2.set_xlabel("t [s]")
    ax2.set_ylabel("speed [m/s]")
    ax2.legend(fontsize=8)
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(0, t_end))
    fig.colorbar(sm, ax=[ax, ax2], label="planning time [s]", fraction=0.03)
    save_figure_as(fig, path)
    plt.close(fig)


def candidates_figure(run: Run, t: float, path: Path) -> None:
    at = run.plans[run.plans["t"] == t]
    ego = at[at["kind"] == "ego"]
    pred = at[at["kind"] == "prediction"]
    fig, ax = plt.subplots(figsize=(11, 4.8), dpi=110)
    draw_road(ax, run.road)
    _draw_boxes(ax, _vehicles_at(run, t), alpha=0.5)
    labelled = set()
    for name, g in ego.groupby("candidate", sort=False):
        g = g.sort_values("step")
        applied, feasible = bool(g["applied"].iloc[0]), bool(g["feasible"].iloc[0])
        kind = "applied" if applied else ("feasible" if feasible else "rejected")
        style = {"applied": ("tab:green", "-", 2.5), "feasible": ("tab:blue", "-", 1.0),
                 "rejected": ("tab:red", ":", 1.0)}[kind]  # fmt: skip
        ax.plot(g["x"], g["y"], color=style[0], ls=style[1], lw=style[2], zorder=5,
                label=kind if kind not in labelled else None)  # fmt: skip
        labelled.add(kind)
        if applied:
            ax.annotate(name, g[["x", "y"]].to_numpy()[-1], fontsize=7, color="tab:green")
    for k, (_, g) in enumerate(pred.groupby("vehicle_id", sort=False)):
        g = g.sort_values("step")
        ax.plot(g["x"], g["y"], ".", color="tab:purple", ms=4, zorder=6,
                label="predicted centres" if k == 0 else None)  # fmt: skip
    _frame_axes(ax, ego[["x", "y"]].to_numpy())
    n_ok = int(ego.groupby("candidate")["feasible"].first().sum())
    _finish_xy(
        fig, ax, path,
        f"candidates at t = {t:.1f} s: {ego['candidate'].nunique()} evaluated, {n_ok} feasible",
    )  # fmt: skip


def write_figures(folder: Path, out: Path | None = None, at: float | None = None) -> list[Path]:
    """The four figures of the module docstring for run ``folder``, into ``out`` (default: the
    run folder); ``ValueError`` for a folder that is not a run with plans, or ``at`` outside
    it."""
    run = Run(folder)
    t = run.step_at(at)
    out = Path(out) if out is not None else run.folder
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / name for name in FIGURES]
    prediction_error_figure(run, paths[0])
    predictions_figure(run, t, paths[1])
    planned_vs_executed_figure(run, paths[2])
    candidates_figure(run, t, paths[3])
    return paths
