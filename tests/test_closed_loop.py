"""The NNMPC in closed loop with the real SUMO (constant-velocity and Social-GAN predictors)."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from cosim.planners import make_planner
from cosim.simulation import Simulation
from cosim.studies.batch import run_batch, summarize
from cosim.studies.runs import expand
from sumo_scenarios import PRESETS
from tests.helpers import config


@pytest.mark.parametrize("preset", list(PRESETS))
def test_nnmpc_merges_without_collision(preset):
    cfg = config(preset, seed=1, planner={"name": "nnmpc", "predictor": "cv"})
    with Simulation(cfg, make_planner(cfg)) as sim:
        sim.run()
    assert sim.outcome == "success", sim.referee.detail
    log = sim.recorder.ego_log()
    # Merged: ends centred in the target lane, with the planner's diagnostics logged.
    assert log["lane_index"].iloc[-1] == sim.target
    assert {"diag_chosen", "diag_evaluate_ms", "diag_eps_lng"} <= set(log.columns)
    assert log.loc[log["replanned"], "intention"].isin(["target", "nudge", "source", "accelerate",
                                                        "decelerate", "brake"]).all()  # fmt: skip


def test_nnmpc_nudges_and_waits_in_dense_aggressive_traffic():
    cfg = config("agg-dense", seed=NUDGE_SEED, planner={"name": "nnmpc", "predictor": "cv"})
    with Simulation(cfg, make_planner(cfg)) as sim:
        sim.run()
    log = sim.recorder.ego_log()
    src = sim.road.lanes[sim.source]
    _, d = src.project(log[["x_true", "y_true"]].to_numpy())
    waiting_nudged = (log["lane_index"] == sim.source) & (d > 0.4) & (log["speed_true"] < 1.0)
    assert waiting_nudged.sum() >= 10  # half a second or more standing at the boundary
    assert sim.outcome == "success"


NUDGE_SEED = 5  # a seed where the ego stands nudged for 7.8 s before it merges


@pytest.mark.parametrize(
    "preset, seed",
    [
        ("agg-dense", 3),  # with CV (before the 5 cm tolerance) the ego stood beside a driver
        ("agg-sparse", 1),  # the ego stops level with a driver it stopped, then turns out
    ],
)
def test_nnmpc_with_the_shipped_sgan_gets_out_of_standoffs(preset, seed):
    cfg = config(preset, seed=seed, planner={"name": "nnmpc", "predictor": "sgan"})
    with Simulation(cfg, make_planner(cfg)) as sim:
        sim.run()
    assert sim.outcome == "success", sim.referee.detail
    log = sim.recorder.ego_log()
    assert log["diag_predictor_fallbacks"].fillna(0).sum() == 0
    assert log.loc[log["replanned"], "plan_ms"].notna().all()


@pytest.mark.slow
@pytest.mark.parametrize(
    "predictor",
    [
        "cv",
        "sgan",
    ],
)
def test_twenty_seeds_per_preset_no_collision_and_90_percent_success(tmp_path, predictor):
    specs = expand(
        list(PRESETS), ["nnmpc"], runs=20, seed=0, overrides=[f"planner.predictor={predictor}"]
    )
    df = run_batch(specs, tmp_path, workers=2)
    table = summarize(df)
    print(table.to_string())
    assert (df["outcome"] != "collision").all()
    assert (table["success_%"] >= 90).all()


def test_batch_writes_one_row_per_run(tmp_path):
    specs = expand(
        ["agg-dense"], ["keep-lane", "sumo"], runs=1, seed=5, overrides=["sim.time_limit=5"]
    )
    df = run_batch(specs, tmp_path, workers=2)
    assert len(df) == 2 and set(df["planner"]) == {"keep-lane", "sumo"}
    assert (tmp_path / "results.parquet").exists()
    assert set(df["outcome"]) <= {"timeout", "success", "collision"}


def test_bench_prints_the_contract_keys():
    res = subprocess.run(
        [sys.executable, "-m", "cosim", "bench", "--json", "--quick"],
        capture_output=True, text=True, env=os.environ.copy(),
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    data = json.loads(res.stdout)
    assert set(data["planner_step_ms"]) >= {"nnmpc/sgan", "nnmpc/cv", "keep-lane/-"}
    for v in data["planner_step_ms"].values():
        assert 0 < v["median"] <= v["p99"]
    assert set(data["spiral"]) >= {
        "casadi_ms",
        "scipy_ms",
        "speedup",
        "casadi_end_error_m",
        "scipy_end_error_m",
    }
    assert data["spiral"]["casadi_end_error_m"] < 0.05
    assert (
        np.isfinite(data["realtime_factor"]["closed_loop"])
        and data["realtime_factor"]["bare_sumo"] > 0
    )
    scaling = data["scaling"]
    for key in ("nnmpc/sgan", "nnmpc/cv"):
        rows = scaling["planner_step_ms"][key]
        assert [r["vehicles"] for r in rows] == [3, 6, 12, 24]
        assert all(r["median_ms"] > 0 for r in rows)
    sizes = [r["vehicles"] for r in scaling["sim_step_ms"]]
    assert sizes == sorted(sizes) and sizes[-1] > 4 * sizes[0]  # traffic really grows
    assert all(r["step_ms"] > 0 for r in scaling["sim_step_ms"])
