"""Small real-world-style SUMO networks for the tests, made here with netconvert.

Each is a straight road along +x (lanes 3.2 m wide, edges of 100 m unless said) with what real
maps have and generated roads do not: a bus-only lane, a sidewalk, an on-ramp's acceleration
lane that is added and dropped again, turn-only lanes before a junction.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

from sumo_scenarios.generator import sumo_binary

W = 3.2  # [m] lane width


def _netconvert(folder: Path, name: str, nodes: str, edges: str, connections: str = "") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{name}.nod.xml").write_text(f"<nodes>\n{nodes}\n</nodes>\n")
    (folder / f"{name}.edg.xml").write_text(f"<edges>\n{edges}\n</edges>\n")
    cmd = [
        sumo_binary("netconvert"),
        "--node-files", str(folder / f"{name}.nod.xml"),
        "--edge-files", str(folder / f"{name}.edg.xml"),
        "--output-file", str(folder / f"{name}.net.xml"),
        "--no-turnarounds", "true", "--offset.disable-normalization", "true",
        "--no-warnings", "true",
    ]  # fmt: skip
    if connections:
        (folder / f"{name}.con.xml").write_text(f"<connections>\n{connections}\n</connections>\n")
        cmd += ["--connection-files", str(folder / f"{name}.con.xml")]
    subprocess.run(cmd, check=True, capture_output=True)
    return folder / f"{name}.net.xml"


def _nodes(xs: list[float], y: float = 0.0) -> str:
    return "\n".join(f'<node id="n{i}" x="{x}" y="{y}" type="priority"/>' for i, x in enumerate(xs))


def _straight(folder: Path, name: str, lanes: int, extra: str = "", inner: str = "") -> Path:
    """``lanes`` lanes over three 100 m edges e0, e1, e2; ``extra`` attributes and ``inner``
    elements on every edge."""
    edges = "\n".join(
        f'<edge id="e{i}" from="n{i}" to="n{i + 1}" numLanes="{lanes}" speed="13.9" '
        f'width="{W}" {extra}>{inner}</edge>'
        for i in range(3)
    )
    return _netconvert(folder, name, _nodes([0, 100, 200, 300]), edges)


def bus_lane(folder: Path) -> Path:
    """Three lanes over three edges (e0, e1, e2); lane 0 is bus-only (``allow="bus"``)."""
    return _straight(folder, "bus_lane", 3, inner='<lane index="0" allow="bus"/>')


def sidewalk(folder: Path) -> Path:
    """Two car lanes with a sidewalk (lane 0, pedestrians only) over three edges."""
    return _straight(folder, "sidewalk", 2, extra='sidewalkWidth="2.0"')


def bus_only_edge(folder: Path) -> Path:
    """Two lanes over four edges; on e1 lane 0 is bus-only (a work zone's bus lock): the car
    lane 0 of e2 starts anew after it."""
    parts = []
    for i in range(4):
        lane = '<lane index="0" allow="bus"/>' if i == 1 else ""
        parts.append(
            f'<edge id="e{i}" from="n{i}" to="n{i + 1}" numLanes="2" speed="13.9" '
            f'width="{W}">{lane}</edge>'
        )
    return _netconvert(folder, "bus_only_edge", _nodes([0, 100, 200, 300, 400]), "\n".join(parts))


def on_ramp(folder: Path, main_lanes: int = 2, accel: float = 120.0) -> Path:
    """A motorway of ``main_lanes`` lanes: ``up`` (150 m), ``acc`` (``accel`` m, one lane more:
    the acceleration lane 0, fed by the ramp ``ramp``), ``down`` (150 m).  Lanes are laid out to
    the right of the edge line (``spreadType="right"``), so the main lanes stay in line."""
    n = main_lanes
    nodes = "\n".join(
        [
            '<node id="a" x="0" y="0" type="priority"/>',
            '<node id="m" x="150" y="0" type="priority"/>',
            f'<node id="e" x="{150 + accel}" y="0" type="priority"/>',
            f'<node id="z" x="{300 + accel}" y="0" type="priority"/>',
            f'<node id="r" x="60" y="{-(n + 1) * W - 12}" type="priority"/>',
        ]
    )
    edges = "\n".join(
        [
            f'<edge id="up" from="a" to="m" numLanes="{n}" speed="27.8" width="{W}" '
            'spreadType="right" priority="3"/>',
            f'<edge id="acc" from="m" to="e" numLanes="{n + 1}" speed="27.8" width="{W}" '
            'spreadType="right" priority="3"/>',
            f'<edge id="down" from="e" to="z" numLanes="{n}" speed="27.8" width="{W}" '
            'spreadType="right" priority="3"/>',
            f'<edge id="ramp" from="r" to="m" numLanes="1" speed="16.7" width="{W}" '
            f'priority="1" shape="60,{-(n + 1) * W - 12} 140,{-(n + 0.5) * W} '
            f'150,{-(n + 0.5) * W}"/>',
        ]
    )
    cons = [f'<connection from="up" to="acc" fromLane="{i}" toLane="{i + 1}"/>' for i in range(n)]
    cons.append('<connection from="ramp" to="acc" fromLane="0" toLane="0"/>')
    cons += [
        f'<connection from="acc" to="down" fromLane="{i + 1}" toLane="{i}"/>' for i in range(n)
    ]
    cons.append('<connection from="acc" to="down" fromLane="0" toLane="0"/>')  # the merge
    return _netconvert(folder, "on_ramp", nodes, edges, "\n".join(cons))


def turn_lanes(folder: Path) -> Path:
    """An arterial of three lanes (``a``, 150 m) into a junction ``j``: lane 0 goes straight
    and right, lane 1 straight, lane 2 only left; ``b`` (150 m, two lanes) goes on, ``l``
    and ``r`` are the side roads."""
    nodes = "\n".join(
        [
            '<node id="s" x="0" y="0" type="priority"/>',
            '<node id="j" x="150" y="0" type="priority"/>',
            '<node id="t" x="300" y="0" type="priority"/>',
            '<node id="nl" x="150" y="120" type="priority"/>',
            '<node id="nr" x="150" y="-120" type="priority"/>',
        ]
    )
    edges = "\n".join(
        [
            f'<edge id="a" from="s" to="j" numLanes="3" speed="13.9" width="{W}" priority="2"/>',
            f'<edge id="b" from="j" to="t" numLanes="2" speed="13.9" width="{W}" priority="2"/>',
            f'<edge id="l" from="j" to="nl" numLanes="1" speed="13.9" width="{W}" priority="1"/>',
            f'<edge id="r" from="j" to="nr" numLanes="1" speed="13.9" width="{W}" priority="1"/>',
        ]
    )
    cons = "\n".join(
        [
            '<connection from="a" to="b" fromLane="0" toLane="0"/>',
            '<connection from="a" to="r" fromLane="0" toLane="0"/>',
            '<connection from="a" to="b" fromLane="1" toLane="1"/>',
            '<connection from="a" to="l" fromLane="2" toLane="0"/>',
        ]
    )
    return _netconvert(folder, "turn_lanes", nodes, edges, cons)


def lane_drops(folder: Path) -> Path:
    """Three lanes narrowing one lane at a time: e0 and e1 three lanes, e2 two, e3 one."""
    edges = "\n".join(
        f'<edge id="e{i}" from="n{i}" to="n{i + 1}" numLanes="{n}" speed="13.9" width="{W}"/>'
        for i, n in enumerate((3, 3, 2, 1))
    )
    return _netconvert(folder, "lane_drops", _nodes([0, 100, 200, 300, 400]), edges)


def long_motorway(folder: Path) -> Path:
    """Three lanes running north (+y) over a 3 km edge e0, a 200 m edge e1 and a 3 km edge e2:
    a closure on e1 has lane chains of 6.2 km, as a motorway's lanes run on between junctions."""
    nodes = "\n".join(
        f'<node id="n{i}" x="0" y="{y}" type="priority"/>'
        for i, y in enumerate((0, 3000, 3200, 6200))
    )
    edges = "\n".join(
        f'<edge id="e{i}" from="n{i}" to="n{i + 1}" numLanes="3" speed="13.9" width="{W}"/>'
        for i in range(3)
    )
    return _netconvert(folder, "long_motorway", nodes, edges)


def wide_junction(folder: Path) -> Path:
    """Two lanes (``a``, 170 m east) into a junction ``j`` 60 m across, whose own lanes (53-59 m,
    ``:j_0_0`` and ``:j_0_1``) bend the road 34 degrees left onto ``b`` (two lanes, 190 m); a
    side road ``l`` leaves ``j`` to the north.  A closure at the start of ``b`` puts the ego's
    start, and its merge, inside the junction."""
    nodes = "\n".join(
        [
            '<node id="s" x="0" y="0" type="priority"/>',
            '<node id="j" x="200" y="0" type="priority" shape="170,-12 230,-12 230,12 170,12"/>',
            '<node id="t" x="380" y="120" type="priority"/>',
            '<node id="nl" x="200" y="150" type="priority"/>',
        ]
    )
    edges = "\n".join(
        [
            f'<edge id="a" from="s" to="j" numLanes="2" speed="13.9" width="{W}" priority="2"/>',
            f'<edge id="b" from="j" to="t" numLanes="2" speed="13.9" width="{W}" priority="2"/>',
            f'<edge id="l" from="j" to="nl" numLanes="1" speed="13.9" width="{W}" priority="1"/>',
        ]
    )
    return _netconvert(folder, "wide_junction", nodes, edges)


def custom_lengths(folder: Path) -> Path:
    """Two lanes over edges e0, e1, e2 drawn 100, 50 and 100 m long with the lengths a user
    gives them in netedit, 300, 400 and 250 m: SUMO's positions run along the lengths."""
    edges = "\n".join(
        f'<edge id="e{i}" from="n{i}" to="n{i + 1}" numLanes="2" speed="13.9" width="{W}" '
        f'length="{length}"/>'
        for i, length in enumerate((300, 400, 250))
    )
    return _netconvert(folder, "custom_lengths", _nodes([0, 100, 150, 250]), edges)
