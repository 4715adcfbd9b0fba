"""Real-world networks: lane permissions, lanes that appear and end, turn lanes, messages.

The networks are made here (``tests/nets.py``) or third-party (``tests/data/nets``, sources and
licences in its SOURCES.md).
"""

import contextlib
import io
import json
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import sumo_scenarios.generator
from cosim.cli import main
from cosim.length_map import LengthMap
from sumo_scenarios import ScenarioError, ScenarioSpec, build
from tests import nets
from tests.helpers import normal_lanes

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
            nets.long_motorway,
            nets.wide_junction,
            nets.custom_lengths,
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
    chains = [normal_lanes(c) for c in files.layout["chains"]]
    assert ":m_0_0" in files.layout["chains"][0]["lanes"]  # the junction's own lane between
    assert chains == [["up_0", "acc_1", "down_0"], ["up_1", "acc_2", "down_1"]]
    # the goal lies on the target lane itself, 50 m ahead of the ego's start
    goal = np.array(files.layout["goal_xy"])
    assert goal[1] == pytest.approx(-0.5 * nets.W, abs=0.05)  # lane 1 of 2, laid out right
    # closed: the acceleration lane; its chain comes from the ramp and ends where it merges
    files = _build(tmp_path, made["on_ramp"], "acc_0", 110.0)
    src = files.layout["chains"][files.layout["source_index"]]
    assert normal_lanes(src) == ["ramp_0", "acc_0"]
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
    assert normal_lanes(files.layout["chains"][files.layout["target_index"]]) == ["a_0", "b_0"]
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
    assert normal_lanes(src) == chain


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


def test_a_lane_id_that_begins_with_a_dash_is_a_value_with_a_space_too(made, tmp_path):
    """OSM and netedit name an edge's reverse direction "-E": ``--closed-lane -E4_2`` must
    reach the network's check (here: no such lane), not argparse's "expected one argument"."""
    from cosim.cli import join_id_values

    assert join_id_values(["run", "--closed-lane", "-E4_2", "--target-lane", "-E4_1"]) == [
        "run", "--closed-lane=-E4_2", "--target-lane=-E4_1",
    ]  # fmt: skip
    assert join_id_values(["--closed-lane", "--closure-pos", "3"]) == [
        "--closed-lane", "--closure-pos", "3",
    ]  # fmt: skip
    for form in (["--closed-lane", "-E4_2"], ["--closed-lane=-E4_2"]):
        code, err = _cosim(
            "run", "--net", str(made["turn_lanes"]), *form, "--closure-pos", "10",
            "--out", str(tmp_path / "run"),
        )  # fmt: skip
        assert code == 2 and "'-E4_2'" in err and "expected one argument" not in err, err


def test_traffic_fills_only_the_stretch_around_the_closure_of_a_long_chain(made, tmp_path):
    """A motorway's lanes run on for kilometres (here 6.2 km chains): traffic goes only into
    the window road.length long around the ego's start, as on a generated road, and the road
    frame's target offset is measured beside the dead end on this north-going road."""
    from cosim.config import resolve_config
    from cosim.planners import make_planner
    from cosim.simulation import Simulation

    files = _build(tmp_path, made["long_motorway"], "e1_1", 100.0)
    chains = files.layout["chains"]
    assert min(c["length"] for c in chains) > 6000.0
    ego_s = files.layout["ego_s"]
    for chain in chains:
        lo, hi = chain["window"]
        assert hi - lo == pytest.approx(300.0, abs=1.0)
    root = ET.parse(files.route_file).getroot()
    placed = [v for v in root.iter("vehicle") if float(v.get("depart")) == 0.0]
    assert 10 < len(placed) < 100  # 885 when the whole chains were filled
    # every driver placed at t = 0 is within 150 m of the ego's start along the road (+y)
    spec = ScenarioSpec(name="long", net_file=str(made["long_motorway"]), closed_lane_id="e1_1",
                        closure_pos=100.0, seed=1)  # fmt: skip
    config = resolve_config(spec, planner="keep-lane", assignments=["sim.time_limit=1"])
    sim = Simulation(config, make_planner(config))
    sim.start()
    try:
        y = sim.state.xy[:, 1]
        ego_y = sim.state.xy[sim.state.index("ego"), 1]
        assert abs(ego_y - (3000.0 + ego_s - chains[0]["offsets"][1])) < 5.0
        assert np.all(np.abs(y - ego_y) < 160.0)
        assert sim.context.target_offset() == pytest.approx(3.2, abs=0.01)
        # the plot turns this north-going road to run left to right, the target lane above
        from cosim.views.plot import road_view

        goal = road_view(sim.context)(sim.context.goal)[0]
        assert goal[0] > 0.0 and goal[1] == pytest.approx(3.2, abs=0.05)
    finally:
        sim.close()


def test_cosim_lanes_lists_closures_that_build_and_names_the_lanes_of_an_edge(tmp_path, capsys):
    """Every closure ``cosim lanes`` offers builds at both ends of its range; an edge id given
    where a lane id belongs is answered with the edge's lanes."""
    from sumo_scenarios.lanes import closure_lanes

    net = DATA / "ramp_merge_2lane.net.xml"
    rows = closure_lanes(net)
    offered = [(r["lane"], r[s]) for r in rows for s in ("right", "left") if r.get(s)]
    assert {lane for lane, _ in offered} >= {"incoming_0", "merging_0", "merging_1"}
    for lane, n in offered:
        assert n["usable"], (lane, n)
        lo, hi = n["closure_pos_m"]
        for pos in (lo + 0.5, hi - 0.5):  # just inside the range
            _build(tmp_path, net, lane, pos, target=n["lane"])
    code = main(["lanes", str(net), "--edge", "merging"])
    out = capsys.readouterr().out
    assert code == 0 and "merging_1" in out and "incoming_0" not in out
    assert "--closed-lane=merging_0" in out  # a command to start from
    code, err = _cosim("lanes", str(net), "--edge", "nope")
    assert code == 2 and "'nope'" in err
    code, err = _cosim("run", "--net", str(net), "--closed-lane", "merging", "--closure-pos",
                       "50", "--out", str(tmp_path / "run"))  # fmt: skip
    assert code == 2 and "is an edge" in err and "merging_0, merging_1" in err, err


def test_refusals_name_the_alternative(made, tmp_path):
    """A bus lane's refusal names the car lanes beside it; a lane whose edge has no second car
    lane names the nearest edge along the road that has."""
    with pytest.raises(ScenarioError, match=r"on this edge: e1_1, e1_2"):
        _build(tmp_path, made["bus_lane"], "e1_0", 60.0)
    with pytest.raises(ScenarioError, match=r"edge 'e1' has one lane for cars, edge 'e2'"):
        _build(tmp_path, made["bus_only_edge"], "e1_1", 60.0)


def test_a_batch_runs_on_a_brought_network_with_the_run_options(tmp_path):
    import pandas as pd

    net = DATA / "ramp_merge_2lane.net.xml"
    out = tmp_path / "study"
    args = ["batch", "--net", str(net), "--closed-lane", "incoming_0", "--closure-pos", "130",
            "--planners", "keep-lane", "--runs", "2", "--workers", "1",
            "--set", "sim.time_limit=2"]  # fmt: skip
    code, err = _cosim(*args, "--out", str(out))
    assert code == 0, err
    df = pd.read_parquet(out / "results.parquet")
    assert sorted(df["seed"]) == [0, 1] and set(df["scenario"]) == {"ramp_merge_2lane"}
    assert set(df["scenario.closed_lane_id"]) == {"incoming_0"}
    assert set(df["scenario.closure_pos"]) == {130.0}
    bad = tmp_path / "bad"
    unknown = [a.replace("incoming_0", "nope_0") for a in args]
    for given, needle in ((unknown, "'nope_0'"), ([*args, "--scenarios", "agg-dense"], "not both")):
        code, err = _cosim(*given, "--out", str(bad))
        assert code == 2 and needle in err and len(err.splitlines()) == 1, err
        assert not bad.exists()


def test_a_brought_demand_replaces_our_traffic_and_meets_our_cooperativeness(tmp_path):
    """``--routes``: the user's flows drive instead of our background traffic; each of their
    drivers gets eta_c, eta_p from the preset's ranges; a routes file that names an edge the
    network lacks, or our ego's id, is refused in one line."""
    from cosim.config import resolve_config
    from cosim.planners import make_planner
    from cosim.simulation import Simulation

    net = DATA / "ramp_merge_2lane.net.xml"
    demand = tmp_path / "demand.rou.xml"
    demand.write_text(
        '<routes>\n<flow id="mine" begin="0" end="60" vehsPerHour="1800" from="incoming" '
        'to="outgoing" departLane="random" departSpeed="max"/>\n</routes>\n'
    )
    spec = ScenarioSpec(name="ramp", net_file=str(net), closed_lane_id="incoming_0",
                        closure_pos=130.0, routes_file=str(demand), seed=1)  # fmt: skip
    files = build(spec, cache=tmp_path / "cache")
    assert files.layout["background_vehicles"] == 0 and files.demand_files[0].is_file()
    config = resolve_config(spec, planner="keep-lane", assignments=["sim.time_limit=20"])
    sim = Simulation(config, make_planner(config))
    sim.start()
    try:
        for _ in range(200):
            sim.step()
        traits = sim.coop.traits
        mine = [k for k in traits if k.startswith("mine")]
        assert len(mine) >= 5 and len(mine) == len(traits)  # only the user's drivers
        t = config.scenario.traffic
        assert all(t.eta_c_min <= traits[k].eta_c <= t.eta_c_max for k in mine)
        assert len({traits[k].eta_c for k in mine}) == len(mine)  # drawn per driver
    finally:
        sim.close()
    for text, needle in (
        ('<routes><flow id="f" begin="0" end="9" number="2" from="nope" to="outgoing"/></routes>',
         "edge 'nope'"),
        ('<routes><vehicle id="ego" depart="0"><route edges="incoming"/></vehicle></routes>',
         "'ego'"),
        ("<additional/>", "not a SUMO routes file"),
    ):  # fmt: skip
        demand.write_text(text)
        code, err = _cosim("run", "--net", str(net), "--closed-lane", "incoming_0",
                           "--closure-pos", "130", "--routes", str(demand),
                           "--out", str(tmp_path / "run"))  # fmt: skip
        assert code == 2 and needle in err and len(err.splitlines()) == 1, err


def test_demand_sumo_refuses_is_one_line_naming_its_reason_in_run_batch_and_api(tmp_path):
    import cosim
    from cosim.studies.runs import RunSpec, run_one

    routes = tmp_path / "bad.rou.xml"
    routes.write_text(
        '<routes><vType id="bad" minGap="-10"/><flow id="f" type="bad" begin="0" end="100" '
        'number="5" from="incoming" to="outgoing"/></routes>'
    )
    net = DATA / "ramp_merge_2lane.net.xml"
    out = tmp_path / "run"
    code, err = _cosim(
        "run", "--net", str(net), "--closed-lane", "merging_0", "--closure-pos", "190",
        "--routes", str(routes), "--planner", "sumo", "--out", str(out), "--quiet",
    )  # fmt: skip
    lines = err.splitlines()
    assert code == 2 and len(lines) == 1 and "minGap" in lines[0] and "SUMO" in lines[0], err
    assert not out.exists()
    spec = ScenarioSpec(name="bad", net_file=str(net), closed_lane_id="merging_0",
                        closure_pos=190.0, routes_file=str(routes))  # fmt: skip
    reason = lines[0].removeprefix("cosim: error: ")
    with pytest.raises(ValueError, match=re.escape(reason)):
        cosim.run(spec, planner="sumo")
    fields = (("name", "bad"), ("net_file", str(net)), ("closed_lane_id", "merging_0"),
              ("closure_pos", 190.0), ("routes_file", str(routes)))  # fmt: skip
    row, path = run_one(RunSpec("bad", "sumo", 0, net=fields))
    assert row["outcome"] == "error" and row["detail"] == reason and path is None


def test_demand_beyond_the_bound_is_refused_before_sumo_loads_it(tmp_path):
    routes = tmp_path / "huge.rou.xml"
    routes.write_text(
        '<routes><flow id="f" begin="0" end="100" number="1000000000" from="incoming" '
        'to="outgoing"/></routes>'
    )
    net = DATA / "ramp_merge_2lane.net.xml"
    out = tmp_path / "run"
    args = ["run", "--net", str(net), "--closed-lane", "merging_0", "--closure-pos", "190",
            "--routes", str(routes), "--planner", "sumo", "--out", str(out), "--quiet"]  # fmt: skip
    code, err = _cosim(*args)
    lines = err.splitlines()
    assert code == 2 and len(lines) == 1 and "scenario.max_demand = 20000" in lines[0], err
    assert not out.exists()
    routes.write_text(routes.read_text().replace("1000000000", "50"))  # within the bound
    code, err = _cosim(*args, "--set", "sim.time_limit=2")
    assert code == 0, err


def test_gzipped_networks_and_routes_are_read_wherever_sumo_reads_them(tmp_path):
    import gzip

    net = tmp_path / "ramp.net.xml.gz"
    net.write_bytes(gzip.compress((DATA / "ramp_merge_2lane.net.xml").read_bytes()))
    routes = tmp_path / "d.rou.xml.gz"
    routes.write_bytes(gzip.compress(
        b'<routes><flow id="f" begin="0" end="100" number="5" from="incoming" to="outgoing"/>'
        b"</routes>"))  # fmt: skip
    code, err = _cosim("lanes", str(net), "--json")
    assert code == 0, err
    out = tmp_path / "run"
    code, err = _cosim(
        "run", "--net", str(net), "--closed-lane", "merging_0", "--closure-pos", "190",
        "--routes", str(routes), "--planner", "sumo", "--set", "sim.time_limit=2",
        "--out", str(out), "--quiet",
    )  # fmt: skip
    assert code == 0 and (out / "summary.json").is_file(), err


def test_cosim_lanes_lists_the_best_closures_first_and_up_to_its_limit(tmp_path):
    from sumo_scenarios.lanes import format_lanes

    def row(lane, speed, reach, usable=True, admits="passenger"):
        n = {"lane": lane + "_t", "usable": True, "reach_m": reach, "closure_pos_m": [0, 50]}
        return {"lane": lane, "edge": lane, "length_m": 60.0, "speed_m_s": speed,
                "admits": admits, "usable": usable, "left": n}  # fmt: skip

    rows = [row("side_0", 8.3, 900.0), row("bus_0", 30.0, 2000.0, False, "bus " * 8),
            row("motorway_0", 33.3, 2000.0), row("short_0", 33.3, 300.0)]  # fmt: skip
    text = format_lanes(rows, Path("net.xml"), limit=2)
    lines = text.splitlines()
    assert [ln.split()[0] for ln in lines[1:3]] == ["motorway_0", "short_0"]
    assert "2 more lanes" in lines[3] and "--closed-lane=motorway_0" in lines[4]
    assert "bus bus bus bus bus bus bus bus" in format_lanes(rows, Path("net.xml"), limit=0)
    code, err = _cosim("lanes", str(DATA / "ramp_merge_2lane.net.xml"), "--limit", "-1")
    assert code == 2 and "--limit" in err


def test_a_refused_closure_names_the_valid_positions_and_the_lanes_there(tmp_path):
    net = str(DATA / "ramp_merge_2lane.net.xml")
    out = str(tmp_path / "run")
    code, err = _cosim("run", "--net", net, "--closed-lane", "merging_0", "--closure-pos", "500",
                       "--out", out, "--quiet")  # fmt: skip
    assert code == 2 and "valid --closure-pos on 'merging_0': towards merging_1 0-200.1 m" in err
    code, err = _cosim("run", "--net", net, "--closed-lane", "merging_2", "--closure-pos", "50",
                       "--out", out, "--quiet")  # fmt: skip
    assert code == 2 and "merging_0 (cars), merging_1 (cars), merging_2 (cars)" in err, err
    assert not (tmp_path / "run").exists()


def test_a_routes_file_departing_after_the_run_is_warned_of(tmp_path, caplog):
    routes = tmp_path / "late.rou.xml"
    routes.write_text('<routes><flow id="f" begin="50300" end="50400" number="5" '
                      'from="incoming" to="outgoing"/></routes>')  # fmt: skip
    args = ["run", "--net", str(DATA / "ramp_merge_2lane.net.xml"), "--closed-lane", "merging_0",
            "--closure-pos", "190", "--routes", str(routes), "--planner", "sumo",
            "--set", "sim.time_limit=2", "--out", str(tmp_path / "run"), "--quiet"]  # fmt: skip
    code, err = _cosim(*args)  # (a warning of the log: stderr outside pytest's capture)
    assert code == 0 and "no vehicle of routes file" in caplog.text, (err, caplog.text)
    caplog.clear()
    routes.write_text(routes.read_text().replace("50300", "0").replace("50400", "100"))
    code, err = _cosim(*args)
    assert code == 0 and "no vehicle" not in caplog.text, caplog.text


def test_chains_run_through_a_junction_s_own_lanes_to_a_goal_50_m_on(made, tmp_path):
    files = _build(tmp_path, made["wide_junction"], "a_0", 165)
    lay = files.layout
    src, tgt = (lay["chains"][lay[k]] for k in ("source_index", "target_index"))
    assert src["lanes"] == ["a_0", ":j_0_0", "b_0"] and tgt["lanes"] == ["a_1", ":j_0_1", "b_1"]
    assert src["route"] == ["a", "b"]  # no junction edge in a route
    # the ego 30 m behind the broken car, the goal 50 m on across the junction (it was clamped
    # to the end of a_1, 35 m on, when chains jumped the junction)
    chain = sumo_scenarios.generator.LaneChain.from_layout(src)
    lane, pos = chain.locate(lay["ego_s"])
    ego_xy = np.array(sumo_scenarios.generator._xy_on_chain(
        sumo_scenarios.generator._read_net(files.net_file), src, lay["ego_s"]))  # fmt: skip
    assert lane == "a_0" and np.linalg.norm(np.array(lay["goal_xy"]) - ego_xy) > 49.0
    assert lay["goal_xy"][0] > 180.0  # inside the junction (x 170-230)
    # a vehicle is never sent to depart on a junction's lane
    assert all(not edge.startswith(":") for edge, _ in _departures(files))


def test_the_ego_merges_inside_a_junction_and_the_merge_is_seen(made, tmp_path):
    # the closure 5 m into b: the ego starts on the junction's bent lane and merges there
    out = tmp_path / "junction"
    code, err = _cosim(
        "run", "--net", str(made["wide_junction"]), "--closed-lane", "b_0", "--closure-pos", "5",
        "--seed", "1", "--set", "planner.predictor=cv", "--out", str(out), "--quiet",
    )  # fmt: skip
    summary = json.loads((out / "summary.json").read_text())
    assert code == 0 and summary["outcome"] == "success", (err, summary["detail"])
    assert summary["time_to_merge_s"] is not None and not summary["collided_with"]
    road = json.loads((out / "road.json").read_text())
    assert all(len(lane) > 4 for lane in road["lanes"])  # the junction's bend is drawn


def test_custom_lane_lengths_give_sumo_s_distances_on_the_map(made, tmp_path, capsys):
    net = made["custom_lengths"]
    assert main(["lanes", str(net), "--limit", "0"]) == 0
    listing = capsys.readouterr().out
    assert "400.0m*" in listing and "drawn 100 m" in listing
    out = tmp_path / "custom"
    code, err = _cosim(
        "run", "--net", str(net), "--closed-lane", "e1_0", "--closure-pos", "200",
        "--planner", "sumo", "--seed", "1", "--out", str(out), "--quiet",
    )  # fmt: skip
    summary = json.loads((out / "summary.json").read_text())
    assert code == 0 and summary["outcome"] == "success", (err, summary["detail"])
    assert not summary["collisions"]
    # every vehicle's centre on the map lies where SUMO's lane position puts it: the chain
    # offset of its edge plus its front's position less half its length
    traj = pd.read_parquet(out / "trajectories.parquet")
    offset = {"e0": 0.0, "e1": 300.0, "e2": 700.0}
    errors = []
    for step in ET.parse(out / "fcd.xml").getroot().iter("timestep"):
        t = float(step.get("time"))
        if t not in (5.0, 20.0):
            continue
        at = traj[np.isclose(traj.t, t)].set_index("vehicle_id")
        for v in step.iter("vehicle"):
            edge = v.get("lane").rsplit("_", 1)[0]
            if edge in offset and v.get("id") in at.index:
                s = offset[edge] + float(v.get("pos")) - float(at.loc[v.get("id"), "length"]) / 2
                errors.append(at.loc[v.get("id"), "x"] - s)
    assert len(errors) > 20 and np.max(np.abs(errors)) < 0.05
    road = json.loads((out / "road.json").read_text())
    assert road["lanes"][0][-1][0] == pytest.approx(950.0, abs=0.1)  # 300 + 400 + 250 m


def test_the_length_map_is_inverted_by_its_world_map_and_keeps_directions():
    shapes = [np.array([[0.0, 0.0], [100.0, 0.0]]), np.array([[100.0, 0.0], [130.0, 40.0]])]
    lmap = LengthMap(shapes, [3.0, 2.0], [0.0])  # drawn 100 and 50 m, 300 and 100 m long
    rng = np.random.default_rng(0)
    xy = np.column_stack([rng.uniform(-10, 140, 50), rng.uniform(-3, 3, 50)])
    psi = rng.uniform(-0.3, 0.3, 50)
    mxy, mpsi = lmap.to_map(xy, psi)
    back, bpsi = lmap.to_world(mxy, mpsi)
    np.testing.assert_allclose(back, xy, atol=1e-9)
    np.testing.assert_allclose(bpsi, psi, atol=1e-9)
    # 300 m along the first lane on the map, its end where the second starts, 100 m more
    assert lmap.map.length == pytest.approx(400.0)
    end, _ = lmap.to_map(np.array([[100.0, 0.0]]))
    assert end[0] == pytest.approx([300.0, 0.0])
    # a direction across the road stays across it, one along it stays along it
    _, across = lmap.to_map(np.array([[50.0, 0.0]]), np.array([np.pi / 2]))
    assert across[0] == pytest.approx(np.pi / 2)
    assert LengthMap.along(shapes, [1.0, 1.002], [0.0], [1.0, 1.002]) is None


def test_a_later_begin_warms_a_brought_demand_up_from_several_files(tmp_path):
    # demand from 50 300 s over two routes files, one of its vTypes in an additional file
    (tmp_path / "a.rou.xml").write_text(
        '<routes><flow id="f" begin="50300" end="52000" period="2.5" from="incoming" '
        'to="outgoing" departLane="best" departSpeed="max"/></routes>'
    )
    (tmp_path / "b.rou.xml").write_text(
        '<routes><flow id="g" type="slow" begin="50300" end="52000" period="4" '
        'from="incoming" to="outgoing" departLane="1"/></routes>'
    )
    (tmp_path / "t.add.xml").write_text('<additional><vType id="slow" maxSpeed="5"/></additional>')
    net = DATA / "ramp_merge_2lane.net.xml"
    base = ["run", "--net", str(net), "--closed-lane", "incoming_0", "--closure-pos", "130",
            "--planner", "sumo", "--quiet"]  # fmt: skip
    out = tmp_path / "late"
    code, err = _cosim(*base, "--routes", str(tmp_path / "a.rou.xml"), "--routes",
                       str(tmp_path / "b.rou.xml"), "--additional", str(tmp_path / "t.add.xml"),
                       "--begin", "50500", "--out", str(out))  # fmt: skip
    summary = json.loads((out / "summary.json").read_text())
    assert code == 0 and summary["outcome"] != "error", (err, summary["detail"])
    traj = pd.read_parquet(out / "trajectories.parquet")
    start = set(traj[traj.t == 0.0].vehicle_id)
    # the run's clock starts at its begin, with 200 s of the demand already on the road
    assert traj.t.min() == 0.0 and summary["sim_time_s"] <= 80.0
    assert len(start) > 10 and any(v.startswith("g.") for v in start)
    replay = ET.parse(out / "replay.sumocfg").getroot()
    assert replay.find("begin").get("value") == "50200"
    # refused in one line: a begin without demand, a negative one, files without a network
    for args, needle in (
        (["--begin", "10"], "--begin needs --routes"),
        (["--routes", str(tmp_path / "a.rou.xml"), "--begin", "-5"], "scenario.begin"),
    ):
        code, err = _cosim(*base, *args, "--out", str(tmp_path / "no"))
        assert code == 2 and needle in err and len(err.splitlines()) == 1, err
    code, err = _cosim("run", "--scenario", "agg-dense", "--additional",
                       str(tmp_path / "t.add.xml"), "--out", str(tmp_path / "no"))  # fmt: skip
    assert code == 2 and "need --net" in err and not (tmp_path / "no").exists()
