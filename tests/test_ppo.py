"""The PPO baseline: a tiny smoke training, and its policy driving as a planner."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import pytest

pytest.importorskip("stable_baselines3")


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", *args], capture_output=True, text=True)


def test_a_tiny_training_writes_a_policy_that_drives_as_the_ppo_planner(tmp_path):
    out = tmp_path / "ppo"
    res = _run("training.cli", "ppo", "--out", str(out), "--steps", "256", "--envs", "1",
               "--demos", "2")  # fmt: skip
    assert res.returncode == 0, res.stderr
    figures = json.loads(res.stdout)
    assert figures["steps"] == 256 and sum(figures["demo_outcomes"].values()) == 2
    assert figures["demo_decisions"] > 20 and 0.0 <= figures["clone_agreement"] <= 1.0
    assert (out / "policy.zip").stat().st_size > 1000 and (out / "curve.png").is_file()
    assert (out / "cloned.zip").is_file()
    with open(out / "curve.csv") as f:
        rows = list(csv.DictReader(f))
    assert rows and all(r["outcome"] for r in rows)  # every finished episode has its outcome
    run = tmp_path / "run"
    res = _run("cosim", "run", "--scenario", "coop-sparse", "--planner", "ppo",
               "--set", f"planner.model={out / 'policy.zip'}", "--set", "sim.time_limit=6",
               "--out", str(run), "--quiet")  # fmt: skip
    assert res.returncode == 0, res.stderr
    summary = json.loads((run / "summary.json").read_text())
    assert summary["planner"] == "ppo" and summary["outcome"] in ("success", "collision", "timeout")


@pytest.mark.parametrize(
    "args, needle",
    [
        (["training.cli", "ppo", "--out", "X", "--steps", "0"], "--steps"),
        (["training.cli", "ppo", "--out", "X", "--demos", "-1"], "--demos"),
        (["cosim", "run", "--scenario", "coop-sparse", "--planner", "ppo", "--set",
          "planner.model=missing.zip", "--out", "X"], "missing.zip"),
    ],
)  # fmt: skip
def test_bad_ppo_input_is_one_line_with_status_2(tmp_path, args, needle):
    args = [str(tmp_path / "out") if a == "X" else a for a in args]
    res = _run(*args)
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2 and len(lines) == 1 and needle in lines[0], res.stderr
    assert not (tmp_path / "out").exists()
