"""Trajectory datasets for the Social-GAN from SUMO-only runs of the training family.

A *scene* is one run of ``training_scene(seed)`` driven by SUMO alone (the ego is an ordinary
SUMO vehicle, the closed lane's vehicles merge through the cooperativeness layer).  Every
vehicle's centre is sampled every ``dt`` as the planner reads it (``tracked``, the default):
measured every simulation step by the perception's noisy sensors (``noise_std`` per axis, the
test presets' perception noise) and cleaned by its Kalman filters, the ego's by its EKF, the
run begun mid-drive (``sensors.settled_start``).  The paper added noise to the positions so
that the network copes with noisy perception; this adds it where the planner meets it.  With
``tracked=False``: the true centre plus independent Gaussian noise of ``noise_std`` per axis at
each sample (the first data: on those a network learns to average a velocity out of 0.1 m of
noise every 0.3 s, which constant velocity cannot, and is then twice constant velocity's
one-step error on the filtered histories the planner gives it).

A *sequence* is a window of ``t_obs + t_pred`` consecutive frames, 8 + 8 = 16 by default: the
observation and the planner's whole horizon (8 steps of 0.3 s = 2.4 s), so that ``training eval``
can roll a predictor out over the horizon; a model predicting fewer steps uses the first frames
of each window (``load_split(..., seq_len)``).  Windows start every
``window_stride`` frames) around an *anchor* (the ego; the dead end as well while the ego is
farther than ``radius`` from it): the at most ``max_agents`` vehicles present in every frame of
the window and within ``radius`` of the anchor at the last observed frame.  A sequence is
*interactive* when one of its vehicles yields (under a command of the cooperativeness layer) or
changes lane during the window; each vehicle carries its own ``yields`` / ``merges`` flags too,
and the ego (the planner's vehicle: its future is the plan a planner conditions on) its ``ego``
flag.  Scenes run in the default ``SimConfig`` world (zone A of the cooperativeness layer is the
driver's own path, ``sim.zone_a = "path"``).
``training eval`` reports those groups separately.

Layout of a dataset folder::

    meta.json                  configuration, scene seeds per split, counts
    train/ val/ test/          split by scene seed: no scene is in two splits
        scene_<seed>.txt       every frame, reference text format: frame agent_id x y (tab)
        sequences.parquet      seq, scene, frame (0..T-1), agent, name, x, y, interactive,
                               yields, merges (the agent itself, during the window), ego,
                               heading (the road's direction at the dead end [rad])
"""

from __future__ import annotations

import dataclasses
import json
import multiprocessing
import re
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

SPLITS = ("train", "val", "test")
META = "meta.json"
SEQUENCES = "sequences.parquet"
EGO_NAME = "ego"  # sumo_scenarios.EGO_ID, without importing SUMO to read a dataset


class DatasetError(ValueError):
    """A dataset folder that is missing, empty or malformed."""


@dataclass(frozen=True)
class DatasetConfig:
    scenes: int = 400
    seed: int = 1
    dt: float = 0.3  # [s] the planner's prediction step
    t_obs: int = 8
    t_pred: int = 8  # frames after the observed ones: the planner's horizon, 2.4 s
    window_stride: int = 1  # [frames] between the starts of consecutive windows
    radius: float = 40.0  # [m] the planner's perception radius
    max_agents: int = 13  # the ego and the planner's 12 nearest vehicles
    noise_std: float = 0.1  # [m] per axis: the default perception noise
    tracked: bool = True  # positions through the perception's filters (module docstring)
    time_limit: float = 60.0  # [s] of simulated time per scene at most
    split: tuple[float, float, float] = (0.8, 0.1, 0.1)

    def __post_init__(self) -> None:
        if not (isinstance(self.scenes, int) and self.scenes >= 3):
            raise ValueError(
                f"--scenes must be an integer >= 3 (one per split), got {self.scenes!r}"
            )
        if not (isinstance(self.seed, int) and 0 <= self.seed < 2**31):
            raise ValueError(f"--seed must be an integer in [0, 2^31), got {self.seed!r}")
        for name in ("dt", "radius", "time_limit"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"dataset {name} must be > 0, got {value!r}")
        if not (np.isfinite(self.noise_std) and 0 <= self.noise_std <= 10):
            raise ValueError(f"--noise-std must be in [0, 10] m, got {self.noise_std!r}")
        for name in ("t_obs", "t_pred", "window_stride", "max_agents"):
            if not getattr(self, name) >= 1:
                raise ValueError(f"dataset {name} must be >= 1, got {getattr(self, name)!r}")
        if len(self.split) != 3 or min(self.split) <= 0 or abs(sum(self.split) - 1) > 1e-9:
            raise ValueError(
                f"dataset split must be 3 positive fractions summing to 1: {self.split}"
            )

    @property
    def seq_len(self) -> int:
        return self.t_obs + self.t_pred

    def scene_seeds(self) -> dict[str, list[int]]:
        """Scene seeds of each split: distinct, drawn from ``seed``, split by scene."""
        rng = np.random.default_rng([self.seed, 0x5CE2E])
        seeds: list[int] = []
        while len(seeds) < self.scenes:  # distinct, in order of drawing
            s = int(rng.integers(0, 2**31 - 1))
            if s not in seeds:
                seeds.append(s)
        n_train = max(1, round(self.split[0] * self.scenes))
        n_val = max(1, round(self.split[1] * self.scenes))
        n_train = min(n_train, self.scenes - n_val - 1)
        return {
            "train": seeds[:n_train],
            "val": seeds[n_train : n_train + n_val],
            "test": seeds[n_train + n_val :],
        }


def record_scene(seed: int, cfg: DatasetConfig) -> pd.DataFrame:
    """Frames of one SUMO-only scene: frame, name, x, y (noisy) [m], yielding, lane."""
    from cosim.config import PlannerConfig, RunConfig, SensorConfig, SimConfig
    from cosim.planners import SumoPlanner
    from cosim.simulation import Simulation
    from sumo_scenarios import BROKEN_ID, EGO_ID, training_scene

    # every vehicle of the road in the ego's perception, with the dataset's position noise
    sensors = SensorConfig(
        range=1000.0, perception_std_lon=max(cfg.noise_std, 1e-3),
        perception_std_lat=max(cfg.noise_std, 1e-3),
        perception_scale=1.0 if cfg.noise_std > 0 else 0.0,
    )  # fmt: skip
    run = RunConfig(
        scenario=training_scene(seed),
        planner=PlannerConfig(name="sumo"),
        sim=SimConfig(fcd_output=False, time_limit=cfg.time_limit),
        sensors=sensors,
    )
    sim = Simulation(run, SumoPlanner())
    stride = max(1, round(cfg.dt / run.sim.step_length))
    rows: list[pd.DataFrame] = []
    with sim:
        frame = 0
        while sim.outcome is None:
            if sim.steps % stride == 0:
                st = sim.state
                yielding = sim.coop.yielding()
                xy = _tracked(sim, st) if cfg.tracked else st.xy
                rows.append(
                    pd.DataFrame(
                        {
                            "frame": frame,
                            "name": list(st.ids),
                            "x": xy[:, 0],
                            "y": xy[:, 1],
                            "yielding": [vid in yielding for vid in st.ids],
                            "lane": st.lane,
                        }
                    )
                )
                frame += 1
            sim.step()
        dead_end = sim.context.dead_end
        heading = sim.context.road_heading
    df = pd.concat(rows, ignore_index=True)
    if not cfg.tracked:
        rng = np.random.default_rng([seed, 0xD47A])
        df[["x", "y"]] += rng.normal(0.0, cfg.noise_std, size=(len(df), 2))
    df.attrs.update(
        dead_end=[float(v) for v in dead_end], heading=float(heading), ego=EGO_ID, broken=BROKEN_ID
    )
    return df


def _tracked(sim, st) -> np.ndarray:
    """The centres (n, 2) [m] of the vehicles of ``st``, in its order, as the ego's perception
    has them now: the EKF's estimate for the ego, the track filters' for the others (the
    true centre for one not tracked yet)."""
    from sumo_scenarios import EGO_ID

    ids, poses = sim.perception.current_tracks(st.t)
    est = dict(zip(ids, poses[:, :2], strict=True))
    est[EGO_ID] = sim.perception.ego_estimate[:2]
    return np.array([est.get(vid, st.xy[k]) for k, vid in enumerate(st.ids)], dtype=float)


def scene_sequences(df: pd.DataFrame, cfg: DatasetConfig) -> list[pd.DataFrame]:
    """Sequences (module docstring) of one recorded scene, each with frames 0..seq_len-1."""
    names = sorted(df["name"].unique())
    index = {n: k for k, n in enumerate(names)}
    n_frames = int(df["frame"].max()) + 1
    xy = np.full((n_frames, len(names), 2), np.nan)
    yielding = np.zeros((n_frames, len(names)), dtype=bool)
    lane = np.full((n_frames, len(names)), -2)
    f = df["frame"].to_numpy()
    k = df["name"].map(index).to_numpy()
    xy[f, k] = df[["x", "y"]].to_numpy()
    yielding[f, k] = df["yielding"].to_numpy()
    lane[f, k] = df["lane"].to_numpy()
    ego = index.get(df.attrs["ego"])
    dead_end = np.asarray(df.attrs["dead_end"])
    out = []
    for start in range(0, n_frames - cfg.seq_len + 1, cfg.window_stride):
        win = slice(start, start + cfg.seq_len)
        present = np.flatnonzero(np.isfinite(xy[win, :, 0]).all(axis=0))
        last = xy[start + cfg.t_obs - 1]
        anchors = []
        if ego is not None and ego in present:
            anchors.append(last[ego])
        if not anchors or np.linalg.norm(anchors[0] - dead_end) > cfg.radius:
            anchors.append(dead_end)
        for anchor in anchors:
            dist = np.linalg.norm(last[present] - anchor, axis=1)
            near = present[dist <= cfg.radius][np.argsort(dist[dist <= cfg.radius])]
            near = np.sort(near[: cfg.max_agents])
            if len(near) < 2:
                continue
            merges = (lane[win][:, near] != lane[start][near]).any(axis=0)
            yields = yielding[win][:, near].any(axis=0)
            interactive = bool(yields.any() or merges.any())
            seq = xy[win][:, near]  # (T, n, 2)
            out.append(
                pd.DataFrame(
                    {
                        "frame": np.repeat(np.arange(cfg.seq_len), len(near)),
                        "agent": np.tile(near, cfg.seq_len),
                        "name": np.tile(np.asarray(names, dtype=object)[near], cfg.seq_len),
                        "x": seq[..., 0].ravel(),
                        "y": seq[..., 1].ravel(),
                        "interactive": interactive,
                        "yields": np.tile(yields, cfg.seq_len),
                        "merges": np.tile(merges, cfg.seq_len),
                        "ego": np.tile(near == (-1 if ego is None else ego), cfg.seq_len),
                        "heading": df.attrs["heading"],
                    }
                )
            )
    return out


def _scene_job(args: tuple[int, DatasetConfig]) -> tuple[int, pd.DataFrame | None, list, str]:
    """One scene in a worker: (seed, frames, sequences, "") or (seed, None, [], why it failed).

    A scene SUMO refuses is reported, not raised: libsumo's exceptions do not pickle.
    """
    seed, cfg = args
    try:
        df = record_scene(seed, cfg)
    except Exception as exc:
        return seed, None, [], f"{type(exc).__name__}: {exc}"
    return seed, df, scene_sequences(df, cfg), ""


def is_dataset_file(rel: str) -> bool:
    """Whether ``rel`` (a path inside a folder, "/"-separated; a folder ends in "/") is one a
    dataset folder holds (``cosim.runner.foreign_entries``)."""
    if rel == META:
        return True
    split, _, name = rel.partition("/")
    if split not in SPLITS:
        return False
    if name == "":
        return rel.endswith("/")
    return name == SEQUENCES or re.fullmatch(r"scene_\d+\.txt", name) is not None


def build_dataset(cfg: DatasetConfig, out: Path, workers: int = 2, progress: bool = True) -> dict:
    """Record ``cfg.scenes`` scenes in ``workers`` processes and write the dataset folder ``out``.

    Returns ``meta.json``'s content.  Nothing is left at ``out`` if this fails.
    """
    from cosim.runner import atomic_dir

    seeds = cfg.scene_seeds()
    split_of = {s: name for name, ss in seeds.items() for s in ss}
    counts = {
        name: {"scenes": len(ss), "sequences": 0, "agents": 0, "interactive": 0}
        for name, ss in seeds.items()
    }
    with atomic_dir(out, META, is_dataset_file) as tmp:
        for name in SPLITS:
            (tmp / name).mkdir()
        tables: dict[str, list[pd.DataFrame]] = {name: [] for name in SPLITS}
        next_seq = dict.fromkeys(SPLITS, 0)
        failed: dict[int, str] = {}
        ctx = multiprocessing.get_context("spawn")  # libsumo: one simulation per process
        jobs = [(s, cfg) for s in split_of]
        with ProcessPoolExecutor(workers, mp_context=ctx) as pool:
            bar = tqdm(
                pool.map(_scene_job, jobs), total=len(jobs), desc="scenes", disable=not progress
            )
            for seed, df, seqs, error in bar:
                split = split_of[seed]
                if df is None:
                    failed[seed] = error
                    continue
                agent_num = {n: k for k, n in enumerate(sorted(df["name"].unique()))}
                txt = df.assign(agent=df["name"].map(agent_num))[["frame", "agent", "x", "y"]]
                txt.to_csv(
                    tmp / split / f"scene_{seed}.txt",
                    sep="\t",
                    header=False,
                    index=False,
                    float_format="%.3f",
                )
                for seq in seqs:
                    seq.insert(0, "scene", seed)
                    seq.insert(0, "seq", next_seq[split])
                    next_seq[split] += 1
                    c = counts[split]
                    c["sequences"] += 1
                    c["agents"] += int(seq["agent"].nunique())
                    c["interactive"] += int(seq["interactive"].iloc[0])
                tables[split].extend(seqs)
                bar.set_postfix(sequences=sum(next_seq.values()))
        for name in SPLITS:
            if not tables[name]:
                raise DatasetError(f"split {name!r} has no sequence; use more --scenes")
            pd.concat(tables[name], ignore_index=True).to_parquet(
                tmp / name / SEQUENCES, index=False
            )
        meta = {
            "config": dataclasses.asdict(cfg),
            "scene_seeds": seeds,
            "counts": counts,
            "data_points": sum(c["sequences"] for c in counts.values()),
            "failed_scenes": failed,
        }
        (tmp / META).write_text(json.dumps(meta, indent=1))
    return meta


@dataclass
class Sequences:
    """Padded sequences of one split: positions ``xy`` (N, A, T, 2) [m], ``mask`` (N, A) (the
    real agents of a sequence are its first slots), ``interactive`` (N,), ``scenes`` (N,) scene
    seeds, ``yields`` / ``merges`` / ``ego`` (N, A), ``heading`` (N,) the road's direction [rad].
    At most one agent of a sequence is the ego; sequences anchored at the dead end may have none.
    """

    xy: np.ndarray
    mask: np.ndarray
    interactive: np.ndarray
    scenes: np.ndarray
    yields: np.ndarray
    merges: np.ndarray
    heading: np.ndarray
    ego: np.ndarray

    def __len__(self) -> int:
        return len(self.xy)


REQUIRED = {"seq", "scene", "frame", "agent", "x", "y", "interactive"}


def load_split(folder: Path | str, seq_len: int | None = None) -> Sequences:
    """The sequences of one split folder (``data/sgan/test``) or of ``data/sgan/<split>``.

    With ``seq_len``, the first ``seq_len`` frames of each sequence (a model's t_obs + t_pred;
    the windows of a dataset may be longer).  ``DatasetError`` with the reason when the folder
    is missing, empty or malformed, or its sequences are shorter than ``seq_len``.
    """
    folder = Path(folder)
    path = folder / SEQUENCES
    if not folder.is_dir():
        raise DatasetError(f"dataset folder {str(folder)!r} does not exist")
    if not path.is_file():
        raise DatasetError(f"dataset folder {str(folder)!r} has no {SEQUENCES}")
    try:
        df = pd.read_parquet(path)
    except Exception as exc:  # pyarrow raises several types for a corrupt file
        raise DatasetError(f"{str(path)!r} is not a readable parquet file: {exc}") from None
    missing = REQUIRED - set(df.columns)
    if missing:
        raise DatasetError(f"{str(path)!r} lacks the columns {sorted(missing)}")
    if df.empty:
        raise DatasetError(f"{str(path)!r} holds no sequence")
    if not np.isfinite(df[["x", "y"]].to_numpy(dtype=float)).all():
        raise DatasetError(f"{str(path)!r} holds non-finite positions")
    df = df.sort_values(["seq", "frame", "agent"], kind="stable")
    t = int(df["frame"].max()) + 1
    if seq_len is not None and t < seq_len:
        raise DatasetError(
            f"{str(path)!r} has sequences of {t} frames, the model needs at least {seq_len}"
        )
    seq_ids, seq_idx = np.unique(df["seq"].to_numpy(), return_inverse=True)
    per_seq = df.groupby("seq")["agent"].nunique().to_numpy()
    n, a = len(seq_ids), int(per_seq.max())
    rows = df.groupby(["seq", "frame"]).size().to_numpy()
    if (rows != np.repeat(per_seq, t)).any() or (df.groupby("seq")["frame"].nunique() != t).any():
        raise DatasetError(f"{str(path)!r}: every sequence needs every agent in all {t} frames")
    slot = df.groupby(["seq", "frame"]).cumcount().to_numpy()
    xy = np.zeros((n, a, t, 2))
    mask = np.zeros((n, a), dtype=bool)
    fr = df["frame"].to_numpy()
    xy[seq_idx, slot, fr] = df[["x", "y"]].to_numpy(dtype=float)
    mask[seq_idx, slot] = True
    if "ego" not in df.columns and "name" in df.columns:  # written before the column existed
        df["ego"] = df["name"] == EGO_NAME
    flags = {}
    for name in ("yields", "merges", "ego"):
        flags[name] = np.zeros((n, a), dtype=bool)
        if name in df.columns:  # per-agent flags are optional
            flags[name][seq_idx, slot] = df[name].to_numpy(bool)
    first = df.drop_duplicates("seq")
    # Datasets written before the column existed hold the training family only: heading 0.
    heading = first["heading"].to_numpy(float) if "heading" in df.columns else np.zeros(n)
    if seq_len is not None:
        xy = xy[:, :, :seq_len]
    return Sequences(
        xy, mask, first["interactive"].to_numpy(bool), first["scene"].to_numpy(),
        heading=heading, **flags,
    )  # fmt: skip
