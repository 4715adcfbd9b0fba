"""What a run leaves behind: its logs, as frames, and its summary.

Per tick the recorder keeps the true traffic (``trajectories.parquet``), the ego's row
(``ego.parquet``: command applied from t, estimate and true state at t, lane, yielding drivers,
the planner's diagnostics when it planned), each candidate's cost and rejection
(``candidates.parquet``) and the planner's record of what it weighed (``plans.parquet``).
``summary`` gathers ``summary.json``.  Columns and units: docs/outputs.md.  Frames are pandas
DataFrames (pandas imported only when asked for).
"""

from __future__ import annotations

import math
from collections import Counter

import numpy as np

from cosim.config import RunConfig
from cosim.metrics import comfort_metrics, ride_metrics, time_to_merge
from cosim.referee import Referee
from cosim.traffic import TrafficState
from cosim.versions import versions
from nnmpc.interface import Planner, PlannerOutput, PlanRecord, RoadContext
from nnmpc.vehicle import BicycleParams
from sumo_scenarios import EGO_ID

TRAJECTORY_COLUMNS = (
    "t", "vehicle_id", "is_ego", "x", "y", "heading", "speed", "length", "width", "lane_index",
)  # fmt: skip
PLAN_COLUMNS = (
    "t", "kind", "candidate", "feasible", "applied", "vehicle_id", "step", "step_dt", "x", "y",
    "heading", "speed",
)  # fmt: skip
CANDIDATE_COLUMNS = ("t", "candidate", "cost", "reject", "chosen")
MAX_LISTED = 20  # collisions listed in summary.json


def prediction_errors(ego_rows: list[dict]) -> dict[str, float | None]:
    """The run's real-time prediction error (the paper's Fig. 9): the time average over the
    planning steps of the adaptive margin's errors [m], along and across the vehicles'
    headings (each step's: the largest over the vehicles of the mean |one-step error| over the
    last ``ade_window`` steps; ``nnmpc.margin``).  None for a planner without a margin."""
    out: dict[str, float | None] = {}
    for part in ("lng", "lat"):
        key = f"diag_pred_error_{part}_m"
        values = [r[key] for r in ego_rows if r.get("replanned") and key in r]
        finite = np.array([v for v in values if v is not None and np.isfinite(v)], dtype=float)
        out[f"pred_error_{part}_m"] = float(finite.mean()) if len(finite) else None
    return out


TIMEOUT_WINDOW = 20.0  # [s] the end of a timed-out run its detail describes


class Recorder:
    """The logs of one run, appended tick by tick."""

    def __init__(self) -> None:
        self.ego_rows: list[dict] = []
        self.candidate_rows: list[dict] = []  # candidates.parquet
        self.plan_records: list[tuple[float, PlanRecord]] = []  # (t, what the planner weighed)
        self._traj: list[tuple] = []

    def traffic(self, st: TrafficState) -> None:
        """Every vehicle's true state at ``st.t``."""
        self._traj.append(
            (st.t, st.ids, st.xy.copy(), st.psi.copy(), st.v.copy(), st.length, st.width,
             st.lane.copy())
        )  # fmt: skip

    def plan(self, t: float, out: PlannerOutput) -> None:
        if out.record is not None:
            self.plan_records.append((t, out.record))

    def ego(
        self,
        st: TrafficState,
        u: np.ndarray,
        estimate: np.ndarray,
        z_now: np.ndarray,
        plan: PlannerOutput | None,
        replanned: bool,
        yielding: set[str],
        plan_ms: float,
    ) -> None:
        """The ego's row at ``st.t``: ``u`` (a, delta) applied from t, its filtered
        ``estimate`` and true ``z_now`` (x, y, psi, v), the ``plan`` it drives and whether it
        was made now (``replanned``, in ``plan_ms``), the drivers yielding to it."""
        i = st.index(EGO_ID)
        row = {
            "t": st.t,
            "accel_cmd": float(u[0]),
            "steer_cmd": float(u[1]),
            "intention": plan.intention if plan else "",
            "replanned": replanned,
            "x_est": estimate[0], "y_est": estimate[1],
            "heading_est": estimate[2], "speed_est": estimate[3],
            "x_true": z_now[0], "y_true": z_now[1],
            "heading_true": z_now[2], "speed_true": z_now[3],
            "lane_index": int(st.lane[i]),
            "yielding_drivers": len(yielding),
            "yielding_ids": ",".join(sorted(yielding)),
            "plan_ms": plan_ms if replanned else np.nan,
        }  # fmt: skip
        if replanned and plan is not None:
            for key, value in plan.diagnostics.items():
                if key == "candidates":  # a table of its own, one row per candidate
                    chosen = plan.diagnostics.get("chosen")
                    self.candidate_rows += [
                        {"t": st.t, **c, "chosen": c["candidate"] == chosen} for c in value
                    ]
                else:
                    row[f"diag_{key}"] = value
        self.ego_rows.append(row)

    # -- summary.json --------------------------------------------------------------------------

    def summary(
        self,
        config: RunConfig,
        planner: Planner,
        referee: Referee,
        vehicle: BicycleParams,
        extra: dict,
        road: RoadContext | None = None,
    ) -> dict:
        """``summary.json``: who ran what, the outcome and its times, the gap merged into
        (``merge_gap``, with ``road``), collisions (ours and, for the ego, SUMO's), comfort and
        ride figures, planner step times, then ``extra`` (``yield_encounters``, ``sim_steps``,
        ``sim_time_s``, ...) in the order given."""
        ego = self.ego_rows
        t = np.array([r["t"] for r in ego])
        in_target = np.array([r["lane_index"] == referee.target for r in ego], dtype=bool)
        accel = np.array([r["accel_cmd"] for r in ego])
        steer = np.array([r["steer_cmd"] for r in ego])
        step_ms = np.array(planner.step_ms) if planner.step_ms else np.array([np.nan])
        success = referee.outcome == "success"
        out = {
            "scenario": config.scenario.name,
            "planner": planner.name,
            "seed": config.scenario.seed,
            "outcome": referee.outcome,
            "detail": referee.detail
            or (
                timeout_reason(self.ego_rows, self.candidate_rows, referee.target, referee.merged)
                if referee.outcome == "timeout"
                else ""
            ),
            "completion_time_s": referee.completion_time,
            "time_to_merge_s": time_to_merge(t, in_target) if success else None,
        }
        out["merge_gap"] = self.merge_gap(out["time_to_merge_s"], referee.target, road)
        out |= {
            "collided_with": list(referee.collided_with),
            "collisions": referee.collisions[:MAX_LISTED],
        }
        head = ("sumo_collisions", "yield_encounters", "yield_encounters_yielded")
        out.update({k: extra[k] for k in head})
        out.update(comfort_metrics(accel, steer, config.sim.step_length, vehicle))
        out.update(ride_metrics(t, steer, accel))
        timed = np.asarray(step_ms, dtype=float)
        timed = timed[np.isfinite(timed)]  # none: a run that never planned (refused at start)
        out["planner_step_ms_median"] = float(np.median(timed)) if len(timed) else math.nan
        out["planner_step_ms_p99"] = float(np.percentile(timed, 99)) if len(timed) else math.nan
        out.update(prediction_errors(ego))
        out.update({k: v for k, v in extra.items() if k not in head})
        out.update({f"version_{k}": v for k, v in versions().items()})
        out["config"] = config.to_dict()
        return out

    def merge_gap(self, t_merge: float | None, target: int, road: RoadContext | None) -> int | None:
        """The gap the ego merged into, counted from where it started: of the vehicles in the
        target lane at the first recorded step, those ahead of the ego (along the target
        lane's centre) when it merges at ``t_merge`` [s] less those ahead of it at the start
        (one that has left the network is ahead).  0: the gap beside the ego at the start;
        k > 0: k vehicles let past, a gap k farther back; k < 0: a gap ahead, the queue's
        front farther ahead (the paper: the farther ahead, the shorter the completion time).
        None without a merge, a road or a record."""
        if t_merge is None or road is None or not self._traj:
            return None
        k = next((i for i, rec in enumerate(self._traj) if rec[0] >= t_merge - 1e-9), None)
        if k is None:
            return None
        ahead = []
        for rec in (self._traj[0], self._traj[k]):
            ids, lanes = list(rec[1]), rec[7]
            if EGO_ID not in ids:
                return None
            along = dict(
                zip(ids, road.target_line.project(np.asarray(rec[2])[:, :2])[0], strict=True)
            )
            ahead.append({v for v in ids if along[v] > along[EGO_ID]})
            if rec is self._traj[0]:
                queue = {
                    v for v, lane in zip(ids, lanes, strict=True) if lane == target and v != EGO_ID
                }
        start, merged = ahead
        left = queue - set(self._traj[k][1])  # arrived at their routes' ends: ahead
        return len(queue & (merged | left)) - len(queue & start)

    # -- frames ----------------------------------------------------------------------------------

    def trajectories(self):
        """One row per vehicle per step (true states), as a pandas DataFrame."""
        import pandas as pd

        cols = {k: [] for k in TRAJECTORY_COLUMNS}
        for t, ids, xy, psi, v, length, width, lane in self._traj:
            n = len(ids)
            cols["t"].append(np.full(n, t))
            cols["vehicle_id"].append(np.array(ids, dtype=object))
            cols["is_ego"].append(np.array([vid == EGO_ID for vid in ids]))
            cols["x"].append(xy[:, 0])
            cols["y"].append(xy[:, 1])
            cols["heading"].append(psi)
            cols["speed"].append(v)
            cols["length"].append(length)
            cols["width"].append(width)
            cols["lane_index"].append(lane.astype(np.int64))
        df = pd.DataFrame({k: np.concatenate(v) if v else [] for k, v in cols.items()})
        df["vehicle_id"] = df["vehicle_id"].astype(str)
        return df

    def ego_log(self):
        import pandas as pd

        return pd.DataFrame(self.ego_rows)

    def candidates_log(self):
        """Every candidate the planner weighed (``candidates.parquet``; pandas): one row per
        planning time ``t`` [s] and ``candidate``, with its ``cost`` (NaN if rejected),
        ``reject`` (the constraint that rejected it, "" if none) and ``chosen``; the same
        columns for every planner (no rows for planners without candidates)."""
        import pandas as pd

        frame = pd.DataFrame(self.candidate_rows, columns=list(CANDIDATE_COLUMNS))
        return frame.astype({"t": float, "cost": float, "chosen": bool})

    def plans_log(self):
        """What the planner weighed at every planning step (``plans.parquet``; pandas).

        One row per planning time ``t`` [s], ``candidate`` and horizon ``step`` (0 = now, one
        per ``step_dt`` [s]), ``kind`` "ego" (x, y [m], heading [rad], speed [m/s] of that
        candidate's planned state; ``feasible``, ``applied``) or "prediction" (the centre the
        predictor gave vehicle ``vehicle_id`` under the applied plan; steps from 1).  Empty for
        planners without such a record (keep-lane, sumo).
        """
        import pandas as pd

        parts = []
        for t, rec in self.plan_records:
            n_c, n1 = rec.states.shape[:2]
            ego = {
                "t": t, "kind": "ego", "candidate": np.repeat(rec.names, n1),
                "feasible": np.repeat(rec.feasible, n1),
                "applied": np.repeat(np.arange(n_c) == rec.applied, n1), "vehicle_id": EGO_ID,
                "step": np.tile(np.arange(n1), n_c), "step_dt": rec.dt,
                "x": rec.states[..., 0].ravel(), "y": rec.states[..., 1].ravel(),
                "heading": rec.states[..., 2].ravel(), "speed": rec.states[..., 3].ravel(),
            }  # fmt: skip
            parts.append(pd.DataFrame(ego))
            n, n_a = rec.predictions.shape[:2]
            if n_a:
                pred = {
                    "t": t, "kind": "prediction", "candidate": rec.names[rec.applied],
                    "feasible": bool(rec.feasible[rec.applied]), "applied": True,
                    "vehicle_id": np.tile(np.array(rec.agent_ids, dtype=object), n),
                    "step": np.repeat(np.arange(1, n + 1), n_a), "step_dt": rec.dt,
                    "x": rec.predictions[..., 0].ravel(), "y": rec.predictions[..., 1].ravel(),
                    "heading": np.nan, "speed": np.nan,
                }  # fmt: skip
                parts.append(pd.DataFrame(pred))
        if not parts:
            return pd.DataFrame({c: [] for c in PLAN_COLUMNS})
        df = pd.concat(parts, ignore_index=True)[list(PLAN_COLUMNS)]
        df["vehicle_id"] = df["vehicle_id"].astype(str)
        return df

    def ego_path(self, context: RoadContext | None, every_s: float = 0.5):
        """The ego's true path in the road frame, one row per ``every_s`` [s] (pandas).

        Columns ``t`` [s]; ``s`` [m] along the source lane, 0 at the dead end (negative before
        it); ``d`` [m] the lateral offset from the source lane's centre, positive towards the
        target lane.  Comparable across seeds and road shapes (the report's sample paths).
        """
        import pandas as pd

        if not self.ego_rows or context is None:
            return pd.DataFrame({"t": [], "s": [], "d": []})
        t = np.array([r["t"] for r in self.ego_rows])
        keep = np.r_[True, np.diff(np.floor((t - t[0]) / every_s + 1e-9)) > 0]
        keep[-1] = True
        xy = np.array([(r["x_true"], r["y_true"]) for r in self.ego_rows])[keep]
        s, d = context.road_frame(xy)
        return pd.DataFrame({"t": t[keep], "s": s, "d": d})


def timeout_reason(
    ego_rows: list[dict], candidate_rows: list[dict], target: int, merged: bool,
    window: float = TIMEOUT_WINDOW,
) -> str:  # fmt: skip
    """Why a run timed out, from its last ``window`` seconds of ``ego_rows`` (the recorder's,
    ``ego.parquet``'s) and ``candidate_rows``: how far the ego moved and where, and for a
    planner with candidates how many planning steps had no feasible lane
    change and what rejected them most often (the reason before its "@time")."""
    rows = [r for r in ego_rows if r["t"] >= ego_rows[-1]["t"] - window]
    if not rows:
        return ""
    span = rows[-1]["t"] - rows[0]["t"]
    moved = math.hypot(rows[-1]["x_true"] - rows[0]["x_true"],
                       rows[-1]["y_true"] - rows[0]["y_true"])  # fmt: skip
    where = ("in the target lane, short of the goal" if rows[-1]["lane_index"] == target
             else "merged once, back out of the target lane" if merged
             else "without having merged")  # fmt: skip
    text = f"in its last {span:.0f} s the ego moved {moved:.1f} m, {where}"
    t0 = rows[0]["t"]
    lane_changes = [c for c in candidate_rows
                    if c["t"] >= t0 and c["candidate"].startswith("target")]  # fmt: skip
    if lane_changes:
        steps = {c["t"] for c in lane_changes}
        open_steps = {c["t"] for c in lane_changes if not c["reject"]}
        reasons = Counter(c["reject"].split("@")[0] for c in lane_changes if c["reject"])
        text += (f"; no lane change was feasible at {len(steps) - len(open_steps)} of its "
                 f"{len(steps)} planning steps")  # fmt: skip
        if reasons:
            why, n = reasons.most_common(1)[0]
            text += f", rejected most often by {why} ({100 * n / reasons.total():.0f} %)"
    return text
