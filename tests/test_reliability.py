"""What an adversarial user and a hostile machine do to the command lines: checkpoints that
carry code, outputs that cannot be written, values SUMO refuses, batches whose runs cannot
work, folders that stop accepting writes, worker children killed while they start, and the
exit status of a run the simulator failed."""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import os
import pickle
import signal
import threading
import time
from pathlib import Path

import pandas as pd
import pytest
import torch

from cosim.cli import main as cosim_main
from cosim.studies.runs import RunSpec
from cosim.studies.worker import WorkerSlot
from training.cli import main as training_main


def _call(main, *argv: str) -> tuple[int, list[str]]:
    """``main(argv)`` in this process: exit status and the lines it wrote to stderr."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main(list(argv))
        except SystemExit as exc:
            code = exc.code
    return code, err.getvalue().strip().splitlines()


class _Payload:
    """Unpickling this runs ``open(marker, "w")``: the proof that a checkpoint ran code."""

    def __init__(self, marker: Path) -> None:
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


@pytest.fixture
def evil(tmp_path):
    marker = tmp_path / "PWNED"
    pt = tmp_path / "evil.pt"
    torch.save({"config": {}, "generator": _Payload(marker)}, pt)
    pkl = tmp_path / "evil.pkl"
    pkl.write_bytes(pickle.dumps(_Payload(marker)))
    return marker, pt, pkl


def test_a_checkpoint_that_carries_code_is_refused_without_running_it(tmp_path, evil):
    marker, pt, pkl = evil
    out = tmp_path / "run"
    for model in (pt, pkl):
        args = ["run", "--scenario", "agg-sparse", "--out", str(out)]
        code, err = _call(cosim_main, *args, "--set", f"planner.model={model}")
        assert code == 2 and len(err) == 1 and "refused without running" in err[0], err
        code, err = _call(training_main, "eval", "--model", str(model), "--data", "nowhere")
        assert code == 2 and len(err) == 1 and "refused without running" in err[0], err
    resume = tmp_path / "train"
    resume.mkdir()
    (resume / "last.pt").write_bytes(pt.read_bytes())  # a "resumable" training folder
    code, err = _call(training_main, "train", "--data", "nowhere", "--out", str(resume))
    assert code == 2 and len(err) == 1 and "refused without running" in err[0], err
    assert not marker.exists() and not out.exists()


def test_out_under_a_regular_file_is_one_line_and_status_2(tmp_path):
    afile = tmp_path / "afile"
    afile.write_text("not a folder")
    calls = [
        (cosim_main, "run", "--scenario", "agg-sparse", "--out", f"{afile}/x"),
        (cosim_main, "batch", "--scenarios", "agg-sparse", "--planners", "keep-lane", "--runs",
         "1", "--out", f"{afile}/x"),
        (training_main, "dataset", "--out", f"{afile}/x", "--scenes", "3"),
        (training_main, "train", "--data", "nowhere", "--out", f"{afile}/x"),
    ]  # fmt: skip
    for main, *argv in calls:
        code, err = _call(main, *argv)
        assert code == 2 and len(err) == 1 and "is a file, not a folder" in err[0], (argv, err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write anywhere")
def test_out_in_a_folder_the_user_cannot_write_is_one_line_and_status_2(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    code, err = _call(cosim_main, "run", "--scenario", "agg-sparse", "--out", f"{locked}/x")
    assert code == 2 and len(err) == 1 and "no permission" in err[0], err


def test_values_sumo_refuses_are_refused_before_anything_is_written(tmp_path):
    out = tmp_path / "run"
    for item, needle in [
        ("sim.step_length=1e-300", "sim.step_length"),
        ("sim.time_limit=1e9", "steps"),
        ("sensors.localization_std_heading=1e15", "localization_std_heading"),
    ]:
        code, err = _call(cosim_main, "run", "--scenario", "agg-sparse", "--out", str(out),
                          "--set", item)  # fmt: skip
        assert code == 2 and len(err) == 1 and needle in err[0], (item, err)
    assert not any(tmp_path.iterdir())


def test_a_batch_checks_what_its_runs_need_before_it_writes(tmp_path):
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(b"PK\x03\x04 not a whole checkpoint")
    for model, needle in [(tmp_path / "missing.pt", "does not exist"), (truncated, "unreadable")]:
        out = tmp_path / "batch"
        code, err = _call(
            cosim_main, "batch", "--scenarios", "agg-sparse", "--planners", "keep-lane,nnmpc",
            "--runs", "2", "--out", str(out), "--set", f"planner.model={model}",
        )  # fmt: skip
        assert code == 2 and len(err) == 1 and needle in err[0], err
        assert not out.exists()


def test_a_folder_that_stops_accepting_writes_ends_the_batch_with_the_rows_intact(tmp_path):
    out = tmp_path / "batch"
    args = ["batch", "--scenarios", "coop-sparse", "--planners", "keep-lane", "--seed", "0",
            "--out", str(out), "--workers", "1", "--set", "sim.time_limit=1"]  # fmt: skip
    assert _call(cosim_main, *args, "--runs", "1")[0] == 0
    (out / "paths.parquet").unlink()
    (out / "paths.parquet").mkdir()  # the next write of the paths table cannot land
    code, err = _call(cosim_main, *args, "--runs", "2")
    messages = [line for line in err if "cosim:" in line]  # the rest is the progress bar
    assert code == 1 and len(messages) == 1 and not any("Traceback" in e for e in err), err
    assert str(out) in messages[0] and "cannot write into the batch folder" in messages[0]
    rows = pd.read_parquet(out / "results.parquet")
    assert len(rows) == 1 and rows["outcome"].iloc[0] != "error"


def _kill_children(slot: WorkerSlot, count: int) -> tuple[threading.Thread, threading.Event]:
    """Kill the first ``count`` children ``slot`` starts, while they import; the watcher ends
    once it has, or when the test sets the event it returns (the run is over)."""
    done = threading.Event()

    def watch() -> None:
        killed: set[int] = set()
        while len(killed) < count and not done.is_set():
            proc = slot._proc
            if proc is not None and proc.pid not in killed and proc.poll() is None:
                os.kill(proc.pid, signal.SIGKILL)
                killed.add(proc.pid)
            time.sleep(0.01)

    thread = threading.Thread(target=watch, daemon=True)
    thread.start()
    return thread, done


def test_a_worker_killed_while_starting_is_replaced_once_then_reported_by_its_signal(tmp_path):
    spec = RunSpec("coop-sparse", "keep-lane", 0, ("sim.time_limit=1", "sim.fcd_output=false"))
    slot = WorkerSlot(tmp_path / "batch.log")
    try:
        watcher, done = _kill_children(slot, 1)
        row, _ = slot.run(spec, timeout=120)
        done.set()
        watcher.join()
        assert row["outcome"] != "error", row  # the spec ran, on the second child
        slot.close()
        watcher, done = _kill_children(slot, 2)
        row, _ = slot.run(spec, timeout=120)
        done.set()
        watcher.join()
        assert row["outcome"] == "error"
        assert "failed to start 2 times" in row["detail"] and "SIGKILL" in row["detail"], row
    finally:
        slot.close()


def test_a_run_the_simulator_failed_exits_1_and_still_writes_its_folder(tmp_path):
    out = tmp_path / "run"
    code, err = _call(
        cosim_main, "run", "--scenario", "coop-sparse", "--out", str(out),
        "--planner", "tests.helpers:raising_planner", "--set", "sim.time_limit=2",
    )  # fmt: skip
    assert code == 1 and err and "injected planner failure" in err[-1], err
    assert (out / "summary.json").is_file()
    code, _ = _call(cosim_main, "run", "--scenario", "coop-sparse", "--out", str(out),
                    "--planner", "keep-lane", "--set", "sim.time_limit=1")  # fmt: skip
    assert code == 0  # a timeout is a result of the experiment


def test_messages_name_what_is_actually_wrong(tmp_path):
    from sumo_scenarios import PRESETS, build

    files = build(PRESETS["agg-sparse"])
    routes = tmp_path / "traffic.rou.xml"
    routes.write_bytes(Path(files.route_file).read_bytes())
    no_version = tmp_path / "old.net.xml"
    no_version.write_text('<net>\n  <edge id="e1"/>\n</net>\n')
    truncated = tmp_path / "cut.net.xml"
    truncated.write_bytes(Path(files.net_file).read_bytes()[:3000])
    # the on-ramp's junctions have internal lanes (a generated road's joints have none)
    ramp = build(dataclasses.replace(PRESETS["agg-sparse"], kind="onramp"))
    internal = next(
        part.split('"')[1]
        for part in Path(ramp.net_file).read_text().split("<lane id=")[1:]
        if part.startswith('":')
    )
    lane = ["--closed-lane", "e1_0", "--closure-pos", "30"]
    cases = [
        (["--scenario", "agg-sparse", "--set", "road.length=150"], "road.length 150.0 m is"),
        (["--net", str(routes), *lane], "root element is <routes>"),
        (["--net", str(no_version), *lane], "'version'"),
        (["--net", str(truncated), *lane], "truncated"),
        (["--net", str(ramp.net_file), "--closed-lane", internal, "--closure-pos", "0"],
         "internal lane of junction"),
    ]  # fmt: skip
    for args, needle in cases:
        code, err = _call(cosim_main, "run", *args, "--out", str(tmp_path / "run"))
        assert code == 2 and len(err) == 1 and needle in err[0], (args, err)
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    "setting, needle",
    [
        ("planner.device=meta", "'meta' cannot run the Social-GAN"),
        ("sensors.heading_prior_std=1e308", "heading_prior_std must be in (0, 10]"),
        ("sim.time_limit=1e400", "out of range"),
        ("sim.time_limit=1_0", "expected a float"),
        ("scenario.seed=١٢", "expected an int"),
    ],
)
def test_values_that_would_give_a_silent_wrong_result_are_refused_up_front(
    tmp_path, setting, needle
):
    out = tmp_path / "run"
    code, err = _call(cosim_main, "run", "--scenario", "agg-dense", "--set", setting,
                      "--out", str(out))  # fmt: skip
    assert code == 2 and len(err) == 1 and needle in err[0], err
    assert not out.exists()


def test_a_checkpoint_with_non_finite_weights_is_refused_when_loaded(tmp_path):
    from nnmpc.sgan import model_path

    ckpt = torch.load(model_path("default"), weights_only=True)
    name = next(iter(ckpt["generator"]))
    ckpt["generator"][name] = torch.full_like(ckpt["generator"][name], float("nan"))
    bad = tmp_path / "nan.pt"
    torch.save(ckpt, bad)
    code, err = _call(training_main, "eval", "--model", str(bad), "--data", "nowhere")
    assert code == 2 and len(err) == 1 and "non-finite weights" in err[0], err
    code, err = _call(cosim_main, "run", "--scenario", "agg-dense", "--set", f"planner.model={bad}",
                      "--out", str(tmp_path / "run"))  # fmt: skip
    assert code == 2 and "non-finite weights" in err[0], err


def test_a_fault_inside_the_planner_ends_the_run_as_an_error_with_its_traceback(tmp_path):
    out = tmp_path / "run"
    code, err = _call(cosim_main, "run", "--scenario", "agg-dense", "--planner",
                      "tests.helpers:buggy_nnmpc", "--set", "sim.time_limit=3", "--quiet",
                      "--out", str(out))  # fmt: skip
    assert code == 1 and len(err) == 1 and "ValueError: injected bug" in err[0], err
    detail = json.loads((out / "summary.json").read_text())["detail"]
    first, *trace = detail.splitlines()
    assert first == "ValueError: injected bug in the evaluation"
    assert any("in evaluate" in line for line in trace) and "Traceback" in trace[0]
    spec = RunSpec("agg-dense", "tests.helpers:buggy_nnmpc", 0, ("sim.time_limit=3",))
    from cosim.studies.runs import run_one

    row, _ = run_one(spec)
    assert row["outcome"] == "error" and row["detail"] == detail
