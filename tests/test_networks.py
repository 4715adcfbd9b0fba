"""Real-world networks: lane permissions, lanes that appear and end, turn lanes, messages.

The networks are made here (``tests/nets.py``) or third-party (``tests/data/nets``, sources and
licences in its SOURCES.md).
"""

import contextlib
import io
import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from cosim.cli import main
from sumo_scenarios import ScenarioError, ScenarioSpec, build
from tests import nets

DATA = Path(__file__).parent / "data" / "nets"


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    folder = tmp_path_factory.mktemp("nets")
    return {
        f.__name__: f(folder)
        for f in (
            nets.bus_lane,
            nets.sidewalk,
            nets.bus_only_edge,
            nets.on_ramp,
            nets.turn_lanes,
            nets.lane_drops,
        )  # fmt: skip
    }


def _build(tmp_path, net, lane, pos, target=""):
    spec = ScenarioSpec(
        name="net", net_file=str(net), closed_lane_id=lane, closure_pos=pos,
        target_lane_id=target, seed=1,
    )  # fmt: skip
    return build(spec, cache=tmp_path / "cache")


def _departures(files) -> list[tuple[str, str]]:
    """(first route edge, departLane) of every vehicle in the routes file."""
    root = ET.parse(files.route_file).getroot()
    return [
        (v.find("route").get("edges").split()[0], v.get("departLane")) for v in root.iter("vehicle")
    ]


def _cosim(*args: str) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(list(args))
    return code, err.getvalue().strip()


@pytest.mark.parametrize("net, lane0", [("bus_lane", "bus"), ("sidewalk", "pedestrian")])
def test_lanes_cars_may_not_use_carry_no_traffic_and_no_chain(made, tmp_path, net, lane0):
    files = _build(tmp_path, made[net], "e1_1", 60.0)
    chains = files.layout["chains"]
    assert [c["lanes"][0] for c in chains] == ["e0_1", "e0_2"]  # lane 0 is not a lane of ours
    assert files.layout["source_index"] == 0 and files.layout["target_index"] == 1
    departures = _departures(files)
    assert len(departures) > 20 and all(lane != "0" for _, lane in departures)
    # closing or targeting that lane is refused, naming the lane and what it admits
    with pytest.raises(ScenarioError, match=rf"'e1_0' does not admit passenger cars.*{lane0}"):
        _build(tmp_path, made[net], "e1_0", 60.0)
    with pytest.raises(ScenarioError, match=r"target lane 'e1_0' does not admit passenger"):
        _build(tmp_path, made[net], "e1_1", 60.0, target="e1_0")


def test_sumo_accepts_the_traffic_of_a_network_with_a_sidewalk(made, tmp_path):
    out = tmp_path / "run"
    code, err = _cosim(
        "run", "--net", str(made["sidewalk"]), "--closed-lane", "e1_1", "--closure-pos", "60",
        "--planner", "sumo", "--seed", "2", "--out", str(out), "--set", "sim.time_limit=4",
        "--quiet",
    )  # fmt: skip
    summary = json.loads((out / "summary.json").read_text())
    assert code == 0 and summary["outcome"] != "error", (err, summary["detail"])


def test_a_bus_only_stretch_ends_a_chain_and_traffic_starts_after_it(made, tmp_path):
    files = _build(tmp_path, made["bus_only_edge"], "e2_0", 60.0)
    src, tgt = files.layout["chains"]
    assert src["lanes"] == ["e2_0", "e3_0"] and tgt["lanes"] == ["e0_1", "e1_1", "e2_1", "e3_1"]
    assert ("e1", "0") not in _departures(files)


def test_chains_follow_each_physical_lane_through_an_on_ramp(made, tmp_path):
    # closed: the main road's right lane before the ramp; its lane is acc_1 on the ramp's edge
    files = _build(tmp_path, made["on_ramp"], "up_0", 130.0)
    chains = [c["lanes"] for c in files.layout["chains"]]
    assert chains == [["up_0", "acc_1", "down_0"], ["up_1", "acc_2", "down_1"]]
    # the goal lies on the target lane itself, 50 m ahead of the ego's start
    goal = np.array(files.layout["goal_xy"])
    assert goal[1] == pytest.approx(-0.5 * nets.W, abs=0.05)  # lane 1 of 2, laid out right
    # closed: the acceleration lane; its chain comes from the ramp and ends where it merges
    files = _build(tmp_path, made["on_ramp"], "acc_0", 110.0)
    src = files.layout["chains"][files.layout["source_index"]]
    assert src["lanes"] == ["ramp_0", "acc_0"]
    assert src["route"] == ["ramp", "acc", "down"]  # its drivers go on along the road


def test_drivers_of_dropped_lanes_are_routed_to_the_road_end(made, tmp_path):
    # lanes end one after another; each chain's drivers go on along the lane beside it, and
    # along that one's continuation when it ends too
    files = _build(tmp_path, made["lane_drops"], "e1_1", 50.0)
    chains = files.layout["chains"]
    ends = sorted(len(c["lanes"]) for c in chains)
    assert ends[0] < ends[-1]  # some lanes do end
    assert all(c["route"] == ["e0", "e1", "e2", "e3"] for c in chains), [c["route"] for c in chains]


def test_turn_only_target_lane_is_refused_with_the_lane_to_pick(made, tmp_path):
    with pytest.raises(ScenarioError) as err:
        _build(tmp_path, made["turn_lanes"], "a_1", 140.0)  # target a_2 only turns left
    text = str(err.value)
    assert "edge 'a'" in text and "'a_2'" in text and "turn left" in text
    assert "--target-lane a_0" in text
    files = _build(tmp_path, made["turn_lanes"], "a_1", 140.0, target="a_0")
    assert files.layout["chains"][files.layout["target_index"]]["lanes"] == ["a_0", "b_0"]
    # drivers on the left-turn lane are routed to turn left, not to leave their lane
    assert files.layout["chains"][2]["route"] == ["a", "l"]


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--closed-lane", ":j_0_0", "--closure-pos", "1"], "internal lane of junction 'j'"),
        (["--closed-lane", "a_2", "--closure-pos", "140", "--target-lane", "a_1"], None),
        (["--closed-lane", "a_1", "--closure-pos", "140"], "turn left"),
    ],
)
def test_messages_for_lanes_that_cannot_be_used(made, tmp_path, args, needle):
    out = tmp_path / "run"
    code, err = _cosim(
        "run", "--net", str(made["turn_lanes"]), *args, "--planner", "sumo", "--out", str(out),
        "--set", "sim.time_limit=2", "--quiet",
    )  # fmt: skip
    if needle is None:  # closing the turn lane itself, towards the straight lane: fine
        assert code == 0, err
        return
    assert code == 2 and len(err.splitlines()) == 1 and needle in err, err
    assert not out.exists()


def test_a_routes_file_is_not_a_network(made, tmp_path):
    files = _build(tmp_path, made["bus_lane"], "e1_1", 60.0)
    code, err = _cosim(
        "run", "--net", str(files.route_file), "--closed-lane", "e1_1", "--closure-pos", "60",
        "--out", str(tmp_path / "run"),
    )  # fmt: skip
    assert code == 2 and "is not a SUMO network: its root element is <routes>" in err


@pytest.mark.parametrize(
    "net, lane, pos, chain",
    [
        # the acceleration lane of an on-ramp, from the ramp to its zipper merge
        ("ramp_merge_2lane", "merging_0", 190.0, ["on-ramp_0", "merging_0"]),
        # the main road's right lane: index 0, then 1 beside the acceleration lane (the chain
        # stops 150 m past the goal)
        ("ramp_merge_2lane", "incoming_0", 130.0, ["incoming_0", "merging_1"]),
        ("us101_weave", "gneE0_1", 150.0, ["gneE3_0", "gneE0_1", "gneE4_0"]),
    ],
)
def test_third_party_lanes_are_followed_as_physical_lanes(tmp_path, net, lane, pos, chain):
    files = _build(tmp_path, DATA / f"{net}.net.xml", lane, pos)
    src = files.layout["chains"][files.layout["source_index"]]
    assert src["lanes"] == chain


def test_nnmpc_merges_on_a_third_party_on_ramp(tmp_path):
    out = tmp_path / "ramp"
    code, err = _cosim(
        "run", "--net", str(DATA / "ramp_merge_2lane.net.xml"), "--closed-lane", "merging_0",
        "--closure-pos", "190", "--seed", "1", "--set", "planner.predictor=cv",
        "--out", str(out), "--quiet",
    )  # fmt: skip
    summary = json.loads((out / "summary.json").read_text())
    assert code == 0 and summary["outcome"] == "success", (err, summary["detail"])
    assert not summary["collided_with"]


def test_nnmpc_merges_from_a_generated_on_ramp(tmp_path):
    out = tmp_path / "onramp"
    code, err = _cosim(
        "run", "--scenario", "coop-sparse", "--set", "scenario.kind=onramp", "--seed", "2",
        "--set", "planner.predictor=cv", "--out", str(out), "--quiet",
    )  # fmt: skip
    summary = json.loads((out / "summary.json").read_text())
    assert code == 0 and summary["outcome"] == "success", (err, summary["detail"])
    assert summary["config"]["scenario"]["kind"] == "onramp" and not summary["collided_with"]


def test_sumo_driver_that_leaves_the_road_is_a_result_not_an_error(tmp_path):
    # a free lane right of the closed middle lane: SUMO's driver passes the broken car there,
    # never enters the target lane, and ends its route before the time limit
    out = tmp_path / "exit"
    code, err = _cosim(
        "run", "--net", str(DATA / "merge_exit_3lane.net.xml"), "--closed-lane", "E0_1",
        "--closure-pos", "120", "--planner", "sumo", "--seed", "1", "--out", str(out), "--quiet",
    )  # fmt: skip
    summary = json.loads((out / "summary.json").read_text())
    assert code == 0 and summary["outcome"] == "timeout", (err, summary["detail"])
    assert "end of its route" in summary["detail"] and summary["sim_time_s"] < 80.0


def test_a_gzipped_network_runs_as_the_plain_one_and_a_gzip_bomb_is_refused(tmp_path, monkeypatch):
    import gzip

    import sumo_scenarios.generator as generator

    plain = DATA / "ramp_merge_2lane.net.xml"
    packed = tmp_path / "ramp.net.xml.gz"
    packed.write_bytes(gzip.compress(plain.read_bytes()))
    args = ["run", "--closed-lane", "merging_0", "--closure-pos", "190", "--planner",
            "keep-lane", "--set", "sim.time_limit=3", "--quiet"]  # fmt: skip
    outs = {}
    for net in (plain, packed):
        outs[net] = tmp_path / f"run-{net.name}"
        code, err = _cosim(*args, "--net", str(net), "--out", str(outs[net]))
        assert code == 0, err
    a, b = (json.loads((outs[n] / "summary.json").read_text()) for n in (plain, packed))
    assert a["outcome"] == b["outcome"] and a["sim_steps"] == b["sim_steps"]
    assert b["scenario"] == "ramp"  # the name without .net.xml.gz
    monkeypatch.setattr(generator, "MAX_NET_BYTES", 1 << 20)  # the plain network: 6 kB
    bomb = tmp_path / "bomb.net.xml.gz"
    bomb.write_bytes(gzip.compress(plain.read_bytes() + b" " * (2 << 20)))
    code, err = _cosim(*args, "--net", str(bomb), "--out", str(tmp_path / "bomb"))
    assert code == 2 and "decompresses to more than 1 MiB" in err, err
    not_gzip = tmp_path / "fake.net.xml.gz"
    not_gzip.write_bytes(plain.read_bytes())
    code, err = _cosim(*args, "--net", str(not_gzip), "--out", str(tmp_path / "fake"))
    assert code == 2 and "not gzip" in err, err
