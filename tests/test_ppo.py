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


class _Payload:
    """Unpickling this creates ``marker``: what a crafted policy file would run."""

    def __init__(self, marker: str) -> None:
        self.marker = marker

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _crafted(tmp_path, edit) -> str:
    """The shipped policy zip with its ``data`` JSON changed by ``edit`` (and its name)."""
    import base64
    import pickle
    import zipfile

    from cosim.rl import POLICY

    marker = tmp_path / "ran"
    evil = {":type:": "<class 'x'>", ":serialized:": base64.b64encode(
        pickle.dumps(_Payload(str(marker)))).decode()}  # fmt: skip
    out = tmp_path / "crafted.zip"
    with zipfile.ZipFile(POLICY) as src, zipfile.ZipFile(out, "w") as dst:
        for info in src.infolist():
            body = src.read(info.filename)
            if info.filename == "data":
                data = json.loads(body)
                edit(data, evil)
                body = json.dumps(data).encode()
            dst.writestr(info.filename, body)
    return str(out)


def test_a_policy_file_is_data_a_serialized_payload_never_runs(tmp_path):
    from cosim.config import resolve_config
    from cosim.rl import load_policy, ppo_planner

    def anywhere(data, evil):  # under a key stable-baselines3 would decode, and a new one
        data["lr_schedule"] = data["clip_range"] = data["extra"] = evil

    path = _crafted(tmp_path, anywhere)
    cfg = resolve_config("coop-sparse", planner="ppo", values={"planner.model": path})
    planner = ppo_planner(cfg)  # loads: the payloads are never decoded
    assert not (tmp_path / "ran").exists() and planner.policy is not None
    shipped = ppo_planner(resolve_config("coop-sparse", planner="ppo"))
    import torch

    for a, b in zip(planner.policy.state_dict().values(), shipped.policy.state_dict().values(),
                    strict=True):  # fmt: skip
        assert torch.equal(a, b)

    def in_kwargs(data, evil):  # the one entry read: refused, not decoded
        data["policy_kwargs"] = {"net_arch": [64, 64], "activation_fn": evil}

    with pytest.raises(KeyError, match="policy_kwargs"):
        load_policy(
            _crafted(tmp_path, in_kwargs), shipped.observer.space, planner.policy.action_space
        )
    assert not (tmp_path / "ran").exists()


def test_a_policy_whose_weights_carry_a_pickle_payload_is_refused_in_one_line(tmp_path):
    import pickle
    import zipfile

    from cosim.rl import POLICY

    bad = tmp_path / "policy.zip"
    with zipfile.ZipFile(POLICY) as src, zipfile.ZipFile(bad, "w") as dst:
        for info in src.infolist():
            body = src.read(info.filename)
            if info.filename == "policy.pth":
                body = pickle.dumps(_Payload(str(tmp_path / "ran")))
            dst.writestr(info.filename, body)
    empty = tmp_path / "empty.zip"
    with zipfile.ZipFile(empty, "w"):
        pass
    (tmp_path / "weights.pt").write_bytes(b"not a zip")
    models = (str(bad), str(empty), str(tmp_path / "weights.pt"), str(tmp_path / "nothing.ZIP"),
              "/nonexistent/mypolicy")  # fmt: skip
    for model in models:
        res = _run("cosim", "run", "--scenario", "coop-sparse", "--planner", "ppo", "--set",
                   f"planner.model={model}", "--out", str(tmp_path / "out"), "--quiet")  # fmt: skip
        lines = res.stderr.strip().splitlines()
        assert res.returncode == 2 and len(lines) == 1 and model in lines[0], res.stderr
    assert not (tmp_path / "ran").exists() and not (tmp_path / "out").exists()
