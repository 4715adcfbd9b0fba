"""One configuration tree: every key with a unit and a meaning, the NNMPC's, the tracker's and the
vehicle's parameters settable like any other key, and one resolver for every entry point."""

from __future__ import annotations

import ast
import contextlib
import io
import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from cosim.cli import main
from cosim.config import (
    PARAMETER_SECTIONS,
    RunConfig,
    config_keys,
    nnmpc_params,
    resolve_config,
    tracker_params,
    vehicle_params,
)
from cosim.planners import make_planner
from cosim.simulation import Simulation
from cosim.studies.runs import RunSpec, expand

ROOT = Path(__file__).resolve().parents[1]


def cosim(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cosim", *args], capture_output=True, text=True)


def test_every_key_has_a_unit_and_a_one_line_meaning_in_the_listing_and_its_json():
    keys = config_keys()
    for section in (
        "road",
        "traffic",
        "scenario",
        "sensors",
        "planner",
        "sim",
        *PARAMETER_SECTIONS,
    ):
        assert any(k.startswith(f"{section}.") for k in keys), section
    missing = [k for k, key in keys.items() if not key.unit or not key.meaning]
    assert not missing
    assert all("\n" not in key.meaning for key in keys.values())
    data = json.loads(cosim("scenarios", "--json").stdout)
    assert set(data["help"]) == set(data["parameters"]) == set(keys)
    assert data["help"]["nnmpc.lambda_v"]["unit"] == "-"
    assert data["help"]["vehicle.a_max"] == {"unit": "m/s^2", "meaning": "largest acceleration"}
    assert data["parameters"]["nnmpc.eps_lat"] == 0.3  # the default profile's value
    text = cosim("scenarios").stdout
    line = next(ln for ln in text.splitlines() if ln.strip().startswith("tracker.preview "))
    assert "0.6" in line and " s " in line and "preview" in line.split(" s ", 1)[1]


def test_nnmpc_tracker_and_vehicle_keys_reach_the_planner_the_tracker_and_the_ego():
    config = resolve_config(
        "coop-sparse",
        planner="nnmpc",
        values={"planner.predictor": "cv", "planner.profile": "paper"},
        assignments=[
            "nnmpc.lambda_v=2000", "nnmpc.eps_lng=0.7", "nnmpc.lane_change_speeds=hold,keep",
            "tracker.k_p=1.1", "vehicle.length=4.6", "vehicle.a_max=2.5",
        ],
    )  # fmt: skip
    planner = make_planner(config)
    # an explicit key wins over the profile (paper: eps 0.5 all round)
    assert planner.params.lambda_v == 2000 and planner.params.eps_lng == 0.7
    assert planner.params.eps_lat == 0.5 and planner.params.lane_change_speeds == ("hold", "keep")
    assert planner.vehicle.length == 4.6 == vehicle_params(config).length
    assert tracker_params(config).k_p == 1.1
    # the paper's controllers stay the paper's apart from the key set
    paper = resolve_config("coop-sparse", values={"planner.tracker": "one-step", "tracker.k_p": 1})
    assert tracker_params(paper).one_step and tracker_params(paper).k_p == 1.0
    sim = Simulation(config, planner)
    assert sim.tracker.params.k_p == 1.1 and sim.vehicle.a_max == 2.5
    with sim:  # SUMO's drivers see the ego's real size
        sim.step()
        ego = sim.state.index("ego")
        assert sim.state.length[ego] == pytest.approx(4.6)
    for cls in ("game-tree-rule", "probabilistic-rule"):
        baseline = make_planner(resolve_config("coop-sparse", planner=cls, values=dict(
            (("vehicle.length", 4.6), ("nnmpc.lambda_v", 2000.0)))))  # fmt: skip
        assert baseline.vehicle.length == 4.6 and baseline.params.lambda_v == 2000
    for cls in ("game-tree", "probabilistic"):  # the literature methods: the vehicle and v_ref
        own = make_planner(resolve_config("coop-sparse", planner=cls, values={
            "vehicle.a_max": 2.5, "planner.v_ref": 6.0}))  # fmt: skip
        assert (own.model.a_max, own.model.v_ref) == (2.5, 6.0)


def test_a_value_the_section_has_anyway_is_dropped_so_equal_configurations_key_alike():
    plain = RunSpec("agg-dense", "nnmpc", 3)
    same = RunSpec("agg-dense", "nnmpc", 3, ("nnmpc.lambda_v=3000", "vehicle.length=4"))
    other = RunSpec("agg-dense", "nnmpc", 3, ("nnmpc.lambda_v=2000",))
    assert plain.key == same.key != other.key
    assert set(RunConfig().to_dict()) == {"scenario", "sensors", "planner", "sim"}
    # the paper profile's eps_lng is 0.5: setting 0.5 there changes nothing
    paper = resolve_config("agg-dense", values={"planner.profile": "paper", "nnmpc.eps_lng": 0.5})
    assert paper.nnmpc == {} and nnmpc_params(paper).eps_lng == 0.5
    config = other.config()
    assert RunConfig.from_dict(json.loads(json.dumps(config.to_dict()))) == config


@pytest.mark.parametrize(
    "key, message",
    [
        ("nnmpc.lambda_vv", "did you mean 'nnmpc.lambda_v'?"),
        ("planner.lambda_v", "did you mean 'nnmpc.lambda_v'?"),
        ("vehicle.lenght", "did you mean 'vehicle.length'?"),
        ("sim.time_limt", "did you mean 'sim.time_limit'?"),
        ("traffic.eta_c", "did you mean 'traffic.eta_c_m"),
        ("nnmpc.v_ref", "nnmpc.v_ref is set by planner.v_ref"),
        ("nnmpc.max_agents", "set by planner.max_vehicles"),
        ("tracker.one_step", "set by planner.tracker"),
        ("nosuch.key", "sections: road, traffic"),
    ],
)
def test_a_mistyped_key_gets_the_nearest_one(key, message):
    with pytest.raises(ValueError, match="^.*$") as err:
        resolve_config("coop-sparse", assignments=[f"{key}=1"])
    assert message in str(err.value) and key in str(err.value)


@pytest.mark.parametrize(
    "assignment, message",
    [
        ("nnmpc.horizon=2.5", "nnmpc.horizon (2.5 s) must be a multiple of dt"),
        ("nnmpc.lane_change_speeds=hold,zoom", "zoom"),
        ("vehicle.length=-1", "vehicle.length must be > 0, got -1.0"),
        ("tracker.anchor_gain=2", "tracker.anchor_gain must be in (0, 1]"),
        ("nnmpc.max_agents=3", "planner.max_vehicles"),
        ("nnmpc.dt=fast", "nnmpc.dt='fast': expected a float"),
    ],
)
def test_bad_parameter_values_are_one_line_errors_naming_the_key(tmp_path, assignment, message):
    out = tmp_path / "run"
    err = io.StringIO()  # in this process: the entry point itself is tested in test_cli
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["run", "--scenario", "coop-sparse", "--out", str(out), "--set", assignment])
    lines = err.getvalue().strip().splitlines()
    assert code == 2 and len(lines) == 1 and message in lines[0], err.getvalue()
    assert not out.exists()


def test_a_toml_file_and_a_grid_set_parameter_sections(tmp_path):
    toml = tmp_path / "c.toml"
    toml.write_text(
        '[nnmpc]\nlambda_v = 2000\nlane_change_speeds = ["hold"]\n[vehicle]\nwidth = 2\n'
    )
    config = resolve_config("agg-sparse", base=toml, seed=4)
    assert config.nnmpc == {"lambda_v": 2000.0, "lane_change_speeds": ("hold",)}
    assert config.vehicle == {"width": 2.0} and config.scenario.seed == 4
    specs = expand(["agg-sparse"], ["nnmpc"], 1, 0, grid=[("nnmpc.lambda_v", ["1000", "2000"])])
    assert [nnmpc_params(s.config()).lambda_v for s in specs] == [1000.0, 2000.0]
    assert specs[0].columns()["nnmpc.lambda_v"] == "1000"


def test_batch_config_file_applies_to_every_run_and_may_not_set_what_the_batch_sets(tmp_path):
    toml = tmp_path / "c.toml"
    toml.write_text("[sim]\ntime_limit = 2.0\n[vehicle]\nlength = 4.4\n")
    out = tmp_path / "batch"
    args = ["batch", "--scenarios", "agg-dense", "--planners", "keep-lane", "--runs", "2"]
    res = cosim(*args, "--config", str(toml), "--out", str(out))
    assert res.returncode == 0, res.stderr
    df = pd.read_parquet(out / "results.parquet")
    assert len(df) == 2 and set(df["vehicle.length"]) == {"4.4"}
    assert (df["sim_time_s"] <= 2.0 + 1e-9).all()
    bad = tmp_path / "bad.toml"
    bad.write_text('[planner]\nname = "sumo"\n')
    res = cosim(*args, "--config", str(bad), "--out", str(tmp_path / "b2"))
    assert res.returncode == 2 and "planner.name" in res.stderr and "--planners" in res.stderr
    assert not (tmp_path / "b2").exists()
    res = cosim(*args, "--config", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "b3"))
    assert res.returncode == 2 and "missing.toml" in res.stderr


def _calls(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    return {
        node.func.id if isinstance(node.func, ast.Name) else node.func.attr
        for node in ast.walk(tree)
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name | ast.Attribute)
    }


@pytest.mark.parametrize(
    "module", ["cosim/cli.py", "cosim/api.py", "cosim/studies/runs.py", "cosim/env.py"]
)
def test_the_cli_the_api_batch_specs_and_the_env_resolve_through_one_function(module):
    calls = _calls(ROOT / module)
    assert {"resolve_config", "_resolve"} & calls
    assert not {"RunConfig", "apply_overrides", "get_scenario"} & calls


def test_keys_added_later_leave_a_stored_runs_key_as_it_was_at_their_neutral_value():
    plain = RunSpec("coop-dense", "nnmpc", 4)
    assert "truth" not in plain.config().key_dict()["sensors"]
    assert "ssm" not in plain.config().key_dict()["sim"]
    assert plain.key == RunSpec("coop-dense", "nnmpc", 4, ("sim.ssm=true",)).key
    assert plain.key != RunSpec("coop-dense", "nnmpc", 4, ("sensors.truth=true",)).key
    assert plain.config().to_dict()["sim"]["ssm"] is True  # summary.json still says it


def test_a_config_file_nested_too_deeply_is_one_clear_error(tmp_path):
    from cosim.config import toml_values

    deep = tmp_path / "deep.toml"
    deep.write_text("a = " + "{b = " * 5000 + "1" + "}" * 5000 + "\n")
    with pytest.raises(ValueError, match="nested too deeply"):
        toml_values(deep)
    huge = tmp_path / "huge.toml"
    huge.write_text("[sim]\ntime_limit = 1e400\n")
    with pytest.raises(ValueError, match="sim.time_limit = inf is not a finite number"):
        toml_values(huge)
    three = tmp_path / "three.toml"
    three.write_text("[planner.x.y]\nz = 1\n")
    with pytest.raises(ValueError, match="nested deeper"):
        toml_values(three)
