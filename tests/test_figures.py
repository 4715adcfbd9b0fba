"""``plans.parquet`` (what the planner weighed) and ``cosim figures`` on a real run."""

import json
import os

import numpy as np
import pandas as pd
import pytest

from cosim.views.figures import FIGURES, Run, one_step_errors
from tests.test_cli import cosim


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("fig") / "run"
    res = cosim(
        "run", "--scenario", "coop-sparse", "--seed", "3", "--out", str(out),
        "--set", "planner.predictor=cv", "--set", "sim.time_limit=30",
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    return out


def test_plans_record_every_planning_step(run_dir):
    plans = pd.read_parquet(run_dir / "plans.parquet")
    ego = pd.read_parquet(run_dir / "ego.parquet")
    planned = ego.loc[ego["replanned"], "t"].to_numpy()
    assert np.allclose(np.sort(plans["t"].unique()), planned)
    cands = plans[plans["kind"] == "ego"]
    per_step = cands[cands["step"] == 0].groupby("t")
    assert (per_step["applied"].sum() == 1).all()  # one plan driven per step
    # every candidate of a step starts from the same state: where the planner saw the ego
    first = cands[cands["step"] == 0].groupby("t")[["x", "y"]].agg(["min", "max"])
    assert (first.xs("max", axis=1, level=1) - first.xs("min", axis=1, level=1)).max().max() < 1e-9
    pred = plans[plans["kind"] == "prediction"]
    assert len(pred) and pred["applied"].all() and (pred["step"] >= 1).all()
    assert set(pred["vehicle_id"]) <= set(
        pd.read_parquet(run_dir / "trajectories.parquet")["vehicle_id"]
    )
    road = json.loads((run_dir / "road.json").read_text())
    assert len(road["lanes"]) >= 2 and road["source"] != road["target"]


def test_one_step_prediction_errors_are_small_and_against_the_truth(run_dir):
    err = one_step_errors(Run(run_dir))
    assert len(err) > 100
    # constant velocity over 0.3 s in slow traffic: centimetres to decimetres, never metres
    assert err["along"].abs().mean() < 0.5 and err["across"].abs().mean() < 0.3
    assert err["along"].abs().max() < 3.0


def test_figures_writes_the_four_pngs(run_dir, tmp_path):
    res = cosim("figures", str(run_dir), "--out", str(tmp_path / "figs"))
    assert res.returncode == 0, res.stderr
    for name in FIGURES:
        assert (tmp_path / "figs" / name).stat().st_size > 10_000, name


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--at", "999"], "--at 999 s is outside the run's planning steps"),
        (["missing-folder"], "run folder 'missing-folder' does not exist"),
    ],
)
def test_figures_bad_input_is_one_line_with_status_2(run_dir, tmp_path, args, needle):
    argv = args if args[0] == "missing-folder" else [str(run_dir), *args]
    res = cosim("figures", *argv, "--out", str(tmp_path / "figs"))
    assert res.returncode == 2 and needle in res.stderr and len(res.stderr.splitlines()) == 1
    assert not (tmp_path / "figs").exists()


def test_figures_refuses_a_run_without_plans(tmp_path):
    out = tmp_path / "sumo"
    res = cosim("run", "--scenario", "coop-sparse", "--planner", "sumo", "--out", str(out),
                "--set", "sim.time_limit=5")  # fmt: skip
    assert res.returncode == 0, res.stderr
    res = cosim("figures", str(out))
    assert res.returncode == 2 and "holds no planning records" in res.stderr


def test_the_run_folder_replays_in_sumo_as_it_happened(run_dir, tmp_path):
    """``replay.sumocfg`` (what ``cosim replay`` opens in sumo-gui) moves the ego along the
    recorded trajectory: the replay's own fcd output puts it where the run had it."""
    import shutil
    import subprocess
    import xml.etree.ElementTree as ET

    import sumo

    folder = tmp_path / "copy"
    shutil.copytree(run_dir, folder)
    res = subprocess.run(
        [f"{sumo.SUMO_HOME}/bin/sumo", "-c", "replay.sumocfg", "--fcd-output", "check.xml"],
        cwd=folder, capture_output=True, text=True, check=True,
    )  # fmt: skip
    # a vehicle held at an edge joint for a tick made up the distance with a jump SUMO warned of
    assert "maximum speed" not in res.stderr + res.stdout

    def ego(path):
        return {
            ts.get("time"): (float(v.get("x")), float(v.get("y")))
            for ts in ET.parse(path).getroot().iter("timestep")
            for v in ts.iter("vehicle")
            if v.get("id") == "ego"
        }

    run, again = ego(folder / "fcd.xml"), ego(folder / "check.xml")
    assert len(run) > 100 and set(run) == set(again)
    assert max(np.hypot(run[t][0] - again[t][0], run[t][1] - again[t][1]) for t in run) < 0.01
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):  # never open a GUI
        res = cosim("replay", str(folder))
        assert res.returncode == 2 and "no display for sumo-gui" in res.stderr
    res = cosim("replay", str(tmp_path / "nothing"))
    assert res.returncode == 2 and "cannot be replayed" in res.stderr


def test_animate_writes_a_video_of_the_run(tmp_path):
    out = tmp_path / "short"
    res = cosim("run", "--scenario", "coop-sparse", "--seed", "1", "--out", str(out), "--animate",
                "--set", "planner.predictor=cv", "--set", "sim.time_limit=2")  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert "animating run.mp4: 100%" in res.stderr  # its progress bar, over 20 frames
    video = out / "run.mp4"
    assert video.stat().st_size > 5_000
    from cosim.views.animate import animate  # in this process: no start-up to wait for

    assert animate(out, tmp_path / "clip.gif").read_bytes()[:3] == b"GIF"
    assert animate(out, tmp_path / "frame.png", at=1.0).read_bytes()[1:4] == b"PNG"
    res = cosim("animate", str(out), "--out", str(tmp_path / "clip.avi"))
    assert res.returncode == 2 and "the video is an .mp4 or a .gif" in res.stderr
    assert not (tmp_path / "clip.avi").exists()


def test_one_time_is_one_state_in_trajectories_ego_log_and_fcd(run_dir):
    """At every t, trajectories.parquet, ego.parquet and SUMO's fcd.xml hold the same state (they
    were a step apart: 0.15 m at 3 m/s); SUMO labels the state a step leaves with the step's time
    and a vehicle departing at 0 is at t = 0."""
    import xml.etree.ElementTree as ET

    from sumo_scenarios.frames import front_to_centre, nav_deg_to_heading

    traj = pd.read_parquet(run_dir / "trajectories.parquet")
    ego = pd.read_parquet(run_dir / "ego.parquet")
    assert traj["t"].min() == 0.0 and ego["t"].min() == 0.0
    length = traj.groupby("vehicle_id")["length"].first()
    fcd = []
    for ts in ET.parse(run_dir / "fcd.xml").getroot().iter("timestep"):
        for v in ts.iter("vehicle"):
            vid = v.get("id")
            psi = nav_deg_to_heading(np.array([float(v.get("angle"))]))
            x, y = front_to_centre(float(v.get("x")), float(v.get("y")), psi, length[vid])
            fcd.append((round(float(ts.get("time")), 3), vid, x[0], y[0], float(v.get("speed"))))
    fcd = pd.DataFrame(fcd, columns=["t", "vehicle_id", "x", "y", "speed"])
    traj = traj.assign(t=traj["t"].round(3))
    both = traj.merge(fcd, on=["t", "vehicle_id"], suffixes=("", "_fcd"))
    assert len(both) > 0.95 * len(traj)  # the same times and vehicles
    moving = both[both["speed"] > 1.0]
    assert len(moving) > 1000
    gap = np.hypot(moving["x"] - moving["x_fcd"], moving["y"] - moving["y_fcd"])
    assert gap.max() < 0.03  # fcd.xml's two decimals
    mine = ego.assign(t=ego["t"].round(3)).merge(traj[traj["is_ego"]], on="t")
    assert len(mine) == len(ego)
    assert np.hypot(mine["x_true"] - mine["x"], mine["y_true"] - mine["y"]).max() < 1e-6
    assert np.abs(mine["speed_true"] - mine["speed"]).max() < 1e-6
