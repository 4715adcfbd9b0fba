"""Monte Carlo batches (issue 6): resume after SIGKILL, Dask, fault isolation, the report.

Every run here is a real closed-loop run (SUMO through libsumo, CasADi, the Kalman filters); the
simulated time limits are short so that a test takes seconds.
"""

from __future__ import annotations

import fcntl
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from cosim.studies.batch import run_batch
from cosim.studies.runs import RunSpec, expand
from cosim.studies.store import read_results
from cosim.studies.worker import WorkerSlot
from tests.helpers import BLOCKED_MARKS, HANG_GUARD, wait_until

# Columns that depend on the machine's load, not on the run.
TIMING = ["wall_time_s", "planner_step_ms_median", "planner_step_ms_p99"]
FAST = ["--set", "sim.time_limit=12", "--set", "planner.predictor=cv"]


def cosim(*args: str, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "cosim", *args], capture_output=True, text=True, **kw
    )


def outcomes(df: pd.DataFrame) -> pd.DataFrame:
    """The run-determined part of a results table, one row per run_key, in key order."""
    cols = [c for c in df.columns if c not in TIMING]
    return df[cols].sort_values("run_key").reset_index(drop=True)


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _children(pid: int) -> list[int]:
    out = []
    for task in Path(f"/proc/{pid}/task").glob("*/children"):
        out += [int(x) for x in task.read_text().split()]
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_sigkilled_batch_resumes_to_the_uninterrupted_rows(tmp_path):
    args = ["batch", "--scenarios", "agg-dense", "--planners", "nnmpc,probabilistic",
            "--runs", "3", "--seed", "2", "--workers", "2", *FAST]  # fmt: skip
    ref = cosim(*args, "--out", str(tmp_path / "ref"))
    assert ref.returncode == 0, ref.stderr

    out = tmp_path / "killed"
    proc = subprocess.Popen(
        [sys.executable, "-m", "cosim", *args, "--out", str(out)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip

    def stored() -> int:  # the runs in the journal a running batch appends to
        try:
            return len(read_results(out))
        except ValueError:
            return 0

    wait_until(lambda: stored() >= 2, lambda: proc.poll() is None)
    assert stored() >= 2 and proc.poll() is None, "the batch ended before it could be killed"
    workers = _children(proc.pid)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    # The worker processes die with their parent instead of running on as orphans.
    wait_until(lambda: not any(_alive(w) for w in workers))
    assert workers and not any(_alive(w) for w in workers)
    # Killed outright: the finished runs are in the journal, not yet in the table.
    assert (out / "runs.jsonl").is_file() and not (out / "results.parquet").exists()
    partial = read_results(out)
    assert 2 <= len(partial) < 6

    again = cosim(*args, "--out", str(out))
    assert again.returncode == 0, again.stderr
    assert f"resuming: {len(partial)} of 6 runs" in again.stdout
    final = pd.read_parquet(out / "results.parquet")
    assert len(final) == 6 and final["run_key"].is_unique
    assert not (out / "runs.jsonl").exists()  # folded into the tables when the batch ended
    pd.testing.assert_frame_equal(
        outcomes(final), outcomes(pd.read_parquet(tmp_path / "ref" / "results.parquet"))
    )
    assert not list(out.glob(".*.tmp-*"))

    rep = cosim("report", str(out))
    assert rep.returncode == 0, rep.stderr
    text = (out / "report.md").read_text()
    for planner in ("nnmpc", "probabilistic"):
        assert re.search(rf"^\| {planner} +\| agg-dense +\| 3 ", text, re.M), text
    assert "Paper time" in text and "Table III" not in text
    assert f"{6 - len(partial)} runs (0 errors)" in text  # the resumed invocation's history
    for fig in ("success.png", "time.png", "paths.png"):
        assert (out / fig).stat().st_size > 10_000


@pytest.mark.slow  # the Dask path is in make test through the two scheduler tests below
def test_dask_local_cluster_gives_the_process_executor_rows(tmp_path):
    args = ["batch", "--scenarios", "coop-dense", "--planners", "nnmpc", "--runs", "3",
            "--workers", "2", *FAST]  # fmt: skip
    proc = cosim(*args, "--out", str(tmp_path / "process"))
    assert proc.returncode == 0, proc.stderr
    dask = cosim(*args, "--executor", "dask", "--out", str(tmp_path / "dask"))
    assert dask.returncode == 0, dask.stderr
    a = pd.read_parquet(tmp_path / "process" / "results.parquet")
    b = pd.read_parquet(tmp_path / "dask" / "results.parquet")
    assert len(b) == 3 and set(b["outcome"]) <= {"success", "timeout"}
    pd.testing.assert_frame_equal(outcomes(a), outcomes(b))


def test_dask_executor_runs_on_a_given_scheduler(tmp_path):
    from distributed import LocalCluster

    specs = expand(["agg-sparse"], ["keep-lane"], runs=2, seed=0, overrides=["sim.time_limit=2"])
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        df = run_batch(specs, tmp_path, executor="dask", scheduler=cluster.scheduler_address)
    assert len(df) == 2 and set(df["outcome"]) == {"timeout"}


def test_a_raising_a_crashing_and_a_slow_run_become_errors_and_the_rest_complete(tmp_path):
    short = ("sim.time_limit=2",)
    specs = [
        RunSpec("agg-dense", "tests.helpers:raising_planner", 0, short),
        RunSpec("agg-dense", "tests.helpers:crashing_planner", 0, short),
        RunSpec("agg-dense", "keep-lane", 0, short),
    ]
    df = run_batch(specs, tmp_path / "faults", workers=1).set_index("planner")
    assert df.loc["tests.helpers:raising_planner", "outcome"] == "error"
    assert (
        "RuntimeError: injected planner failure"
        in df.loc["tests.helpers:raising_planner", "detail"]
    )  # noqa: E501
    assert df.loc["tests.helpers:crashing_planner", "outcome"] == "error"
    assert (
        "worker process died (killed by SIGSEGV)"
        in df.loc["tests.helpers:crashing_planner", "detail"]
    )  # noqa: E501
    assert df.loc["keep-lane", "outcome"] == "timeout"  # ran to its 2 s limit after the crash

    # A hung run (a planner that never returns) becomes an error whatever the machine's speed
    # (it never ends by itself, so any limit is exceeded); the folder then takes further runs,
    # which run under the default limit (a short one could fail a quick run on a slow machine).
    hung = RunSpec("agg-dense", "tests.helpers:blocking_planner", 1, short)
    quick = RunSpec("agg-dense", "keep-lane", 1, ("sim.time_limit=0.5",))
    df = run_batch([hung], tmp_path / "slow", workers=1, run_timeout=5.0)
    assert df["outcome"].tolist() == ["error"]
    assert df["detail"].tolist() == ["exceeded the per-run wall-clock limit of 5 s"]
    by_key = run_batch([hung, quick], tmp_path / "slow", workers=1).set_index("run_key")
    assert by_key.loc[hung.key, "outcome"] == "error"  # stored, not rerun
    assert by_key.loc[quick.key, "outcome"] == "timeout"


def test_a_reused_worker_gives_the_same_row_as_a_fresh_one():
    a = RunSpec("agg-dense", "nnmpc", 4, ("sim.time_limit=8", "planner.predictor=cv"))
    b = RunSpec("coop-sparse", "probabilistic", 7, ("sim.time_limit=8",))
    slot = WorkerSlot()
    try:
        first, _ = slot.run(a, 120)
        slot.run(b, 120)
        again, path = slot.run(a, 120)
    finally:
        slot.close()
    assert first["outcome"] != "error", first["detail"]
    for key in first:
        if key not in TIMING:
            assert first[key] == again[key] or (pd.isna(first[key]) and pd.isna(again[key])), key
    assert list(path.columns) == ["t", "s", "d"] and path["t"].is_monotonic_increasing


def test_grid_specs_share_seeds_and_equal_configurations_run_once(tmp_path):
    grid = [("sensors.localization_scale", ["1", "2"]), ("sensors.perception_scale", ["1", "2"])]
    specs = expand(["agg-dense"], ["keep-lane"], runs=2, seed=10, grid=grid)
    assert len(specs) == 8 and sorted({s.seed for s in specs}) == [10, 11]
    plain = RunSpec("agg-dense", "keep-lane", 10)
    same = RunSpec("agg-dense", "keep-lane", 10, ("sensors.localization_scale=1",))
    assert plain.key == same.key != RunSpec("agg-dense", "keep-lane", 11).key

    out = tmp_path / "grid"
    res = cosim("batch", "--scenarios", "agg-dense", "--planners", "keep-lane", "--runs", "1",
                "--grid", "sensors.localization_scale=1,3",
                "--grid", "sensors.perception_scale=1,3",
                "--set", "sim.time_limit=2", "--out", str(out))  # fmt: skip
    assert res.returncode == 0, res.stderr
    df = pd.read_parquet(out / "results.parquet")
    assert len(df) == 4 and set(df["localization_scale"]) == {1.0, 3.0}
    rep = cosim("report", str(out))
    assert rep.returncode == 0, rep.stderr
    text = (out / "report.md").read_text()
    assert "## Table III" in text and "| 3x " in text and "W/ localisation noise" in text


@pytest.mark.parametrize(
    "extra, names",
    [
        (["--executor", "spark"], "'spark'"),
        (["--grid", "sensors.localization_scale=1,x"], "'x'"),
        (["--grid", "nosuch.key=1,2"], "'nosuch.key'"),
        (["--grid", "sensors.perception_scale"], "'sensors.perception_scale'"),
        (["--run-timeout", "0"], "--run-timeout"),
        (["--run-timeout", "inf"], "--run-timeout"),
        (["--run-timeout", "nan"], "--run-timeout"),
        (["--scheduler", "tcp://127.0.0.1:1"], "--scheduler"),
        (["--planners", "nosuch.module:factory"], "'nosuch.module:factory'"),
        (["--runs", "0"], "--runs"),
        (["--runs", "100000000000"], "--runs"),
        (["--set", "scenario.seed=5"], "scenario.seed"),
        (["--grid", "planner.name=nnmpc,sumo"], "planner.name"),
        (["--executor", "dask", "--scheduler", "tcp://127.0.0.1:9"], "tcp://127.0.0.1:9"),
    ],
)
def test_bad_batch_input_is_one_line_exit_2_and_writes_nothing(tmp_path, extra, names):
    out = tmp_path / "out"
    args = ["batch", "--scenarios", "agg-dense", "--planners", "keep-lane", "--out", str(out)]
    res = cosim(*args, *extra)
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and names in lines[0], res.stderr
    assert not out.exists()


def test_a_folder_of_other_files_or_held_by_another_batch_is_refused(tmp_path):
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    args = ["batch", "--scenarios", "agg-dense", "--planners", "keep-lane", "--runs", "1"]
    res = cosim(*args, "--out", str(other))
    assert res.returncode == 2 and "results.parquet" in res.stderr
    assert sorted(p.name for p in other.iterdir()) == ["notes.txt"]

    held = tmp_path / "held"
    held.mkdir()
    with open(held / ".batch.lock", "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        res = cosim(*args, "--out", str(held))
    assert res.returncode == 2 and "another cosim batch" in res.stderr
    assert not (held / "results.parquet").exists()


def test_report_of_a_missing_or_malformed_folder_is_exit_2(tmp_path):
    res = cosim("report", str(tmp_path / "none"))
    assert res.returncode == 2 and "does not exist" in res.stderr
    (tmp_path / "results.parquet").write_text("not parquet")
    res = cosim("report", str(tmp_path))
    assert res.returncode == 2 and "not a readable parquet" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "report.md").exists()


def test_ctrl_c_stops_the_batch_with_a_resume_hint_and_no_children_left(tmp_path):
    out, marks = tmp_path / "out", tmp_path / "blocked"
    marks.mkdir()
    proc = subprocess.Popen(
        [sys.executable, "-m", "cosim", "batch", "--scenarios", "agg-dense",
         "--planners", "tests.helpers:blocking_planner", "--runs", "4", "--workers", "2",
         "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
        env={**os.environ, BLOCKED_MARKS: str(marks)},
        # as from a terminal: a suite started in the background (`make test &`) has Ctrl-C
        # ignored, and an ignored signal stays ignored in every child it starts
        preexec_fn=_default_sigint,
    )  # fmt: skip
    # both workers are inside their first runs (their planners say so), however slow the machine
    assert wait_until(lambda: len(list(marks.iterdir())) >= 2, going=lambda: proc.poll() is None)
    workers = _children(proc.pid)
    assert workers
    os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole process group
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "rerun the same command to resume" in err and "Traceback" not in err
    assert not any(_alive(w) for w in workers)


def test_table_three_needs_the_other_noise_at_one():
    from cosim.studies.report import table_three

    df = pd.DataFrame(
        {"planner": "nnmpc", "scenario": "agg-dense", "outcome": ["success", "timeout"],
         "localization_scale": [2.0, 5.0], "perception_scale": [2.0, 5.0]}
    )  # fmt: skip
    assert table_three(df) is None  # no run has either scale at 1: no Table III, no crash
    df.loc[1, "perception_scale"] = 1.0
    t3 = table_three(df)
    assert t3[["noise", "scale", "runs", "success"]].values.tolist() == [
        ["localisation", 5.0, 1, 0.0]
    ]


def test_the_ablation_table_labels_each_added_extension():
    from cosim.studies.report import ablation_table

    rows = []
    for add, outcomes in (("", ["timeout", "collision"]), ("variants", ["success", "timeout"]),
                          ("variants,nudges", ["success", "success"])):  # fmt: skip
        for seed, outcome in enumerate(outcomes):
            rows.append(
                {"planner": "nnmpc", "scenario": "agg-dense", "seed": seed, "outcome": outcome,
                 "time_to_merge_s": 5.0 + seed if outcome == "success" else None,
                 "planner.profile": "paper", "planner.add": add or None}
            )  # fmt: skip
    ab = ablation_table(pd.DataFrame(rows))
    assert ab["label"].tolist() == ["paper", "+ variants", "+ nudges"]
    assert ab["success"].tolist() == [0.0, 50.0, 100.0]
    assert ab["collision"].tolist() == [50.0, 0.0, 0.0]
    assert ab["merge"].tolist()[1:] == [5.0, 5.5]
    assert ablation_table(pd.DataFrame(rows[:2])) is None  # nothing varied: no ablation


def test_a_lost_dask_scheduler_stops_the_batch_without_error_rows_and_a_rerun_resumes(tmp_path):
    import threading

    from distributed import LocalCluster

    from cosim.studies.batch import SchedulerLost

    specs = expand(["agg-sparse"], ["keep-lane"], runs=6, seed=0, overrides=["sim.time_limit=30"])
    out = tmp_path / "study"
    raised: list[BaseException] = []

    def batch(address: str) -> None:
        try:
            run_batch(specs, out, executor="dask", scheduler=address)
        except BaseException as exc:  # noqa: BLE001 - the test looks at it
            raised.append(exc)

    cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                           dashboard_address=None)  # fmt: skip
    thread = threading.Thread(target=batch, args=(cluster.scheduler_address,))
    thread.start()
    # a run is stored: the batch is under way
    assert wait_until((out / "runs.jsonl").is_file, thread.is_alive)
    cluster.close()  # the scheduler goes away
    thread.join(HANG_GUARD)
    assert not thread.is_alive() and len(raised) == 1 and isinstance(raised[0], SchedulerLost)
    rows = pd.read_parquet(out / "results.parquet")
    assert 1 <= len(rows) < 6 and (rows.outcome != "error").all()
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as again:  # fmt: skip
        df = run_batch(specs, out, executor="dask", scheduler=again.scheduler_address)
    assert len(df) == 6 and (df.outcome == "timeout").all()
