"""The scenario generator: valid SUMO files, layouts, presets, caching, brought networks."""

import dataclasses
import json
import math
import shutil
import xml.etree.ElementTree as ET

import pytest

from sumo_scenarios import (
    PRESETS,
    RoadSpec,
    ScenarioError,
    ScenarioSpec,
    TrafficSpec,
    build,
    get_scenario,
    training_scene,
    validate_xml,
)
from sumo_scenarios.generator import POS_EPS, LaneChain
from tests.helpers import normal_lanes

ROADS = {
    "straight": RoadSpec(),
    "theta35": RoadSpec(heading_deg=35.0),
    "theta-120": RoadSpec(heading_deg=-120.0),
    "three-lanes": RoadSpec(lanes=3),
    "curved": RoadSpec(curvature=0.004, heading_deg=10.0),
}


@pytest.mark.parametrize("road", ROADS.values(), ids=ROADS.keys())
def test_generated_files_validate_against_sumo_schemas(road):
    files = build(dataclasses.replace(PRESETS["coop-dense"], road=road))
    validate_xml(files.net_file, "net_file.xsd")
    validate_xml(files.route_file, "routes_file.xsd")
    layout = files.layout
    assert len(layout["chains"]) == road.lanes
    assert layout["broken_s"] - layout["ego_s"] == pytest.approx(30.0)
    assert layout["background_vehicles"] > 20


def test_schema_validation_catches_a_broken_file(tmp_path):
    files = build(PRESETS["agg-dense"])
    bad = tmp_path / "bad.rou.xml"
    bad.write_text(files.route_file.read_text().replace('depart="0.00"', 'depart="soon"', 1))
    with pytest.raises(ScenarioError, match="routes_file.xsd"):
        validate_xml(bad, "routes_file.xsd")


def test_initial_gaps_follow_the_preset(tmp_path):
    import xml.etree.ElementTree as ET

    for name, mean_gap in (("coop-sparse", 10.0), ("agg-dense", 7.75)):
        files = build(get_scenario(name, seed=3))
        root = ET.parse(files.route_file).getroot()
        target_lane = str(files.layout["target_index"])
        offsets = files.layout["chains"][int(target_lane)]["offsets"]

        def chain_pos(v, offsets=offsets):  # edges e0, e1, ...: the first one indexes the offsets
            return offsets[int(v.find("route").get("edges").split()[0][1:])] + float(
                v.get("departPos")
            )

        pos = sorted(
            chain_pos(v)
            for v in root.iter("vehicle")
            if v.get("depart") == "0.00"
            and v.get("departLane") == target_lane
            and v.get("id").startswith("bg")
        )
        gaps = [b - a - 4.0 for a, b in zip(pos, pos[1:], strict=False)]
        assert sum(gaps) / len(gaps) == pytest.approx(mean_gap, abs=0.6)
        assert min(gaps) > 0.5


def test_build_is_cached_by_spec(tmp_path):
    spec = get_scenario("agg-sparse", seed=5)
    first = build(spec, cache=tmp_path)
    mtime = first.route_file.stat().st_mtime_ns
    again = build(spec, cache=tmp_path)
    assert again.folder == first.folder and again.route_file.stat().st_mtime_ns == mtime
    other = build(dataclasses.replace(spec, seed=6), cache=tmp_path)
    assert other.folder != first.folder
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".build-")]


def test_driver_parameters_are_drawn_per_vehicle():
    import xml.etree.ElementTree as ET

    files = build(get_scenario("coop-dense", seed=2))
    root = ET.parse(files.route_file).getroot()
    bg = [t for t in root.iter("vType") if t.get("id").startswith("bg")]
    speeds = [float(t.get("maxSpeed")) for t in bg]
    taus = [float(t.get("tau")) for t in bg]
    assert all(2.0 <= v <= 5.0 for v in speeds) and len(set(speeds)) == len(speeds)
    assert all(0.875 * 0.8 - 1e-6 <= x <= 0.875 * 1.2 + 1e-6 for x in taus)
    eta_c = [float(p.get("value")) for p in root.iter("param") if p.get("key") == "eta_c"]
    assert all(0.6 <= e <= 1.0 for e in eta_c)


def test_training_family_varies_and_lets_the_closed_lane_merge():
    scenes = [training_scene(s) for s in range(6)]
    assert len({round(s.traffic.mean_gap, 3) for s in scenes}) == 6
    assert all(s.traffic.closed_lane_vehicles and s.traffic.eta_c_max == 1.0 for s in scenes)
    assert training_scene(4) == training_scene(4)
    files = build(scenes[0])
    assert files.layout["background_vehicles"] > 0


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: TrafficSpec(eta_c_max=1.5), "eta_c_max"),
        (lambda: TrafficSpec(mean_gap=-1.0), "mean_gap"),
        (lambda: RoadSpec(lanes=4), "road.lanes"),
        (lambda: ScenarioSpec(closed_lane=2), "closed_lane"),
        (lambda: ScenarioSpec(road=RoadSpec(lanes=3), closed_lane=1, target_lane=3), "target_lane"),
        (lambda: ScenarioSpec(ego_start=280.0), "too short"),
        (lambda: get_scenario("nope"), "unknown scenario"),
    ],
)
def test_bad_specs_are_rejected_with_the_field_named(make, match):
    with pytest.raises((ValueError, KeyError), match=match):
        make()


def test_a_brought_network_with_several_curved_edges(tmp_path):
    # Any network will do; this one is generated, then used as if the user brought it.
    gen = build(
        dataclasses.replace(PRESETS["coop-sparse"], road=RoadSpec(curvature=-0.003, heading_deg=70))
    )
    net = tmp_path / "mine.net.xml"
    shutil.copy(gen.net_file, net)
    spec = ScenarioSpec(
        name="mine", net_file=str(net), closed_lane_id="e1_0", closure_pos=60.0, seed=1
    )
    files = build(spec, cache=tmp_path / "cache")
    layout = files.layout
    assert layout["route_edges"] == ["e0", "e1", "e2"]
    assert layout["source_index"] == 0 and layout["target_index"] == 1
    src = layout["chains"][0]
    assert layout["broken_s"] == pytest.approx(src["offsets"][1] + 60.0)
    validate_xml(files.route_file, "routes_file.xsd")
    with pytest.raises(ScenarioError, match="not in network"):
        build(dataclasses.replace(spec, closed_lane_id="e9_0"), cache=tmp_path / "cache")
    with pytest.raises(ScenarioError, match="past the end"):
        build(dataclasses.replace(spec, closure_pos=500.0), cache=tmp_path / "cache")
    assert json.loads((files.folder / "layout.json").read_text())["spec"]["net_file"] == str(net)


def test_a_position_inside_a_junction_is_clamped_to_the_lane_before_it():
    # Lane a is 100 m long, then 3 m of junction, then lane b: SUMO refuses a stop at 101.5 on a.
    chain = LaneChain(("a_0", "b_0"), (0.0, 103.0), 203.0, (100.0, 100.0))
    assert chain.locate(101.5) == ("a_0", pytest.approx(100.0 - POS_EPS))
    assert chain.locate(50.0) == ("a_0", 50.0)
    assert chain.locate(150.0) == ("b_0", 47.0)
    assert chain.locate(-2.0) == ("a_0", 0.0)


def test_onramp_network_the_ego_on_the_ramp_and_the_goal_past_the_lane_end(tmp_path):
    spec = dataclasses.replace(get_scenario("coop-dense", 3), kind="onramp")
    files = build(spec, cache=tmp_path)
    lay = files.layout
    chains = [normal_lanes(c) for c in lay["chains"]]
    assert chains == [["ramp_0", "acc_0"], ["up_0", "acc_1", "down_0"], ["up_1", "acc_2", "down_1"]]
    assert (lay["source_index"], lay["target_index"]) == (0, 1)
    src = lay["chains"][0]
    acc = src["lanes"].index("acc_0")
    # the ego starts ego_gap before the acceleration lane begins, on the ramp
    assert lay["ego_s"] == pytest.approx(src["offsets"][acc] - spec.ego_gap)
    # the car marking the lane's end stands at its end; the goal is 20 m past it, on lane 1
    lane_len = src["lengths"][acc]
    assert lay["broken_s"] == pytest.approx(src["offsets"][acc] + lane_len - 2.5, abs=0.01)
    goal_x = lay["goal_xy"][0]
    end_x = spec.ego_start + lane_len  # acc starts about at the merge point
    assert 15.0 < goal_x - end_x + 2.5 < 25.0
    assert lay["goal_xy"][1] == pytest.approx(-1.5 * spec.road.lane_width, abs=0.05)
    root = ET.parse(files.route_file).getroot()
    ego = next(v for v in root.iter("vehicle") if v.get("id") == "ego")
    assert ego.find("route").get("edges") == "ramp acc down"
    departures = {
        (v.find("route").get("edges").split()[0], v.get("departLane"))
        for v in root.iter("vehicle")
        if v.get("id").startswith("bg")
    }
    assert not departures & {("ramp", "0"), ("acc", "0")} and ("acc", "1") in departures
    assert lay["background_vehicles"] > 30  # on the through lanes only


@pytest.mark.parametrize(
    "change, needle",
    [
        ({"kind": "ramp"}, "scenario.kind"),
        ({"kind": "onramp", "closed_lane": 1}, "closes the acceleration lane"),
        ({"kind": "onramp", "road": RoadSpec(curvature=0.002)}, "straight road"),
        ({"kind": "onramp", "road": RoadSpec(accel_length=200.0)}, "too short for the on-ramp"),
    ],
)
def test_onramp_spec_refuses_what_it_cannot_build(change, needle):
    with pytest.raises(ValueError, match=needle):
        dataclasses.replace(get_scenario("agg-dense", 0), **change)


def test_onramp_needs_its_own_road_and_a_goal_past_the_lane(tmp_path):
    with pytest.raises(ValueError, match="builds its own road"):
        ScenarioSpec(kind="onramp", net_file=__file__, closed_lane_id="e1_0", closure_pos=5.0)
    with pytest.raises(ValueError, match="at least 5 m needed"):
        dataclasses.replace(get_scenario("agg-dense", 0), kind="onramp", ego_gap=60.0)


JOINTS = {
    "straight": {},
    "curved": {"road": RoadSpec(curvature=0.004, heading_deg=10.0)},
    "onramp": {"kind": "onramp"},
}


@pytest.mark.parametrize("change", JOINTS.values(), ids=JOINTS.keys())
def test_vehicles_cross_the_edge_joints_without_holding_their_position(change, tmp_path):
    """SUMO alone drives every vehicle for 60 s; each step moves it by its speed times the step
    (Euler) along its lane, joints included (a junction lane of no length held it for a tick)."""
    import subprocess

    from sumo_scenarios.generator import sumo_binary

    files = build(dataclasses.replace(get_scenario("coop-dense", 3), **change), cache=tmp_path)
    fcd = tmp_path / "fcd.xml"
    subprocess.run(
        [sumo_binary("sumo"), "-n", str(files.net_file), "-r", str(files.route_file),
         "--step-length", "0.05", "--end", "60", "--fcd-output", str(fcd), "--no-step-log"],
        capture_output=True, check=True,
    )  # fmt: skip
    last: dict[str, tuple[float, float, str]] = {}
    errors = []
    for step in ET.parse(fcd).getroot().iter("timestep"):
        for v in step.iter("vehicle"):
            x, y, lane = float(v.get("x")), float(v.get("y")), v.get("lane")
            before = last.get(v.get("id"))
            last[v.get("id")] = (x, y, lane)
            edge = lane.rsplit("_", 1)[0]
            if before and not (before[2] != lane and before[2].rsplit("_", 1)[0] == edge):
                # not a lane change (SUMO's is a sideways jump): a step along a lane or a joint
                errors.append(
                    abs(math.hypot(x - before[0], y - before[1]) - 0.05 * float(v.get("speed")))
                )
    assert len(errors) > 20_000
    assert max(errors) < 0.02  # fcd.xml's two decimals; a held tick was 0.1 m at 2 m/s
