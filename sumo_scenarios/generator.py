"""Write the SUMO inputs of a scenario: network, routes with one vType per driver, layout.

``build(spec)`` returns a :class:`ScenarioFiles`.  A generated road is written as plain node and
edge XML and converted with ``netconvert``; a brought network is used as it is.  Either way the
*layout* is derived from the network the same way: one chain of lanes per lane of the closed
lane's edge that our cars may use (SUMO's ``allow`` / ``disallow`` for class ``passenger``),
each followed through the network's connections lane by lane, so that a chain is one physical
lane whatever its index on each edge (a lane added by an on-ramp, or dropped, starts or ends
its own chain; a lane whose connections all turn ends it); and SUMO positions
``(lane_id, pos)`` of the ego, the broken car and the goal.  Results are cached under a hash of
the spec (``LANECHANGE_CACHE`` or ``~/.cache/lanechange/scenarios``), written to a temporary
folder and renamed into place so that concurrent builds never see half-written files.

Driver parameters (per background vehicle, one vType each): desired speed, IDM tau,
accel, decel, delta, minGap, and the project-layer cooperativeness eta_c and perception range
eta_p, stored as vehicle ``<param>`` entries.
"""

from __future__ import annotations

import gzip
import hashlib
import json
import math
import os
import shutil
import subprocess
import tempfile
import xml.etree.ElementTree as ET
import xml.sax
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import sumo
import sumolib

from sumo_scenarios.frames import centre_to_front_lane_pos
from sumo_scenarios.spec import VEHICLE_LENGTH, VEHICLE_WIDTH, ScenarioSpec

EGO_ID = "ego"
BROKEN_ID = "broken"
INFLOW_DURATION = 150.0  # [s] upstream traffic keeps coming this long
EDGE_MARGIN = 5.0  # [m] no vehicle is placed closer than this to the chain ends
MIN_GAP_PLACED = 1.0  # [m] smallest initial bumper-to-bumper gap
SHAPE_STEP = 5.0  # [m] spacing of the shape points of a curved edge
# [m] a curved edge's first and last shape segment: the two edges at a joint then head within
# curvature * SHAPE_END of each other, so their lanes' ends meet (they were 0.24 m apart)
SHAPE_END = 0.5
DEMAND = "demand.rou.xml"  # a brought network's own routes, copied into the cache
ADDITIONAL = "additional.add.xml"  # and its additional files
LAYOUT_VERSION = 10  # bump when the layout or the routes change meaning
# a background driver's vType attributes drawn per vehicle (_driver_params), and the lane-change
# model's switches turned off for traffic.lane_changes = false
VTYPE_PARAMS = ("maxSpeed", "tau", "accel", "decel", "delta", "minGap")
LC_OFF = ("lcSpeedGain", "lcKeepRight", "lcCooperative", "lcSublane")
INFLATED_NET = "input.net.xml"  # a brought .net.xml.gz, decompressed into the cache folder
MAX_NET_BYTES = 2 << 30  # a brought network decompresses to at most this (LuST: about 0.1 GiB)
# [m/s] the ego's type in SUMO: above any speed a scenario allows (traffic.speed and the desired
# speeds are at most 40), so that it may depart at the traffic's speed; our planner sets its speed
EGO_MAX_SPEED = 50.0
POS_EPS = 0.01  # [m] kept between a position and its lane's end
MIN_SHAPE = 0.01  # [m] a junction lane drawn shorter than this is not part of a chain (_vias)
VCLASS = "passenger"  # the class of every vehicle we generate (SUMO's default for a vType)
CONTINUING = "sLR"  # connection directions that go on along the road: straight, partly L / R


class ScenarioError(ValueError):
    """A scenario cannot be built from the given spec or network."""


def is_internal(lane_or_edge_id: str) -> bool:
    """Whether an id names a junction's internal lane or edge (SUMO's ":<junction>_...")."""
    return lane_or_edge_id.startswith(":")


@dataclass(frozen=True)
class LaneChain:
    """Lanes carrying one lane of the road through the route, in driving order."""

    lane_ids: tuple[str, ...]
    offsets: tuple[float, ...]  # [m] chain arc length at each lane's start (junctions included)
    length: float  # [m]
    lengths: tuple[float, ...]  # [m] of each lane

    def locate(self, s: float, normal: bool = False) -> tuple[str, float]:
        """SUMO (lane_id, pos) of chain arc length ``s``, clamped into the lane.

        An ``s`` inside a junction gap (between one lane's end and the next one's start), or
        with ``normal`` on a junction's own lane (where no vehicle may depart), maps to the end
        of the lane before it, ``POS_EPS`` short of it: SUMO refuses stops past a lane's end.
        """
        k = int(np.searchsorted(self.offsets, s, side="right") - 1)
        k = min(max(k, 0), len(self.lane_ids) - 1)
        while normal and k > 0 and is_internal(self.lane_ids[k]):
            k -= 1
            s = self.offsets[k] + self.lengths[k]
        return self.lane_ids[k], float(np.clip(s - self.offsets[k], 0.0, self.lengths[k] - POS_EPS))

    @classmethod
    def from_layout(cls, chain: dict) -> LaneChain:
        """The chain of one ``layout.json`` ``chains`` entry."""
        return cls(
            tuple(chain["lanes"]), tuple(chain["offsets"]), chain["length"], tuple(chain["lengths"])
        )


@dataclass(frozen=True)
class ScenarioFiles:
    """Paths of a built scenario and its layout (see ``layout.json``)."""

    folder: Path
    net_file: Path
    route_file: Path  # ours: the ego, the broken car and (unless demand) the background traffic
    layout: dict
    # a brought network's own routes (scenario.routes_file) and additional files, copied
    demand_files: tuple[Path, ...] = ()
    additional_files: tuple[Path, ...] = ()

    @property
    def route_files(self) -> list[Path]:
        """What SUMO loads as routes: ours, then the brought demand."""
        return [self.route_file, *self.demand_files]

    @property
    def chains(self) -> list[LaneChain]:
        return [LaneChain.from_layout(c) for c in self.layout["chains"]]


def sumo_binary(name: str) -> str:
    """Path of a SUMO tool (``sumo``, ``netconvert``) shipped by the eclipse-sumo wheel."""
    path = Path(sumo.SUMO_HOME) / "bin" / name
    if not path.exists():
        raise ScenarioError(f"SUMO tool {name!r} not found at {path}")
    return str(path)


def cache_root() -> Path:
    return (
        Path(os.environ.get("LANECHANGE_CACHE", Path.home() / ".cache" / "lanechange"))
        / "scenarios"
    )


def build(spec: ScenarioSpec, cache: Path | None = None) -> ScenarioFiles:
    """Build (or load from the cache) the SUMO files of ``spec``."""
    if spec.net_file and not Path(spec.net_file).is_file():
        raise ScenarioError(f"network file {spec.net_file!r} does not exist")
    root = cache or cache_root()
    folder = root / f"{spec.digest()}-v{LAYOUT_VERSION}"
    _build_once(folder, "layout.json", lambda tmp: _write_all(spec, tmp))
    layout = json.loads((folder / "layout.json").read_text())
    net = folder / layout["net_file"] if spec.net_file else folder / "road.net.xml"
    demand = tuple(folder / _copy_name(DEMAND, k) for k in range(len(layout.get("demand", []))))
    extra = tuple(
        folder / _copy_name(ADDITIONAL, k) for k in range(len(layout.get("additional", [])))
    )
    return ScenarioFiles(folder, net, folder / "traffic.rou.xml", layout, demand, extra)


def _copy_name(first: str, k: int) -> str:
    """The cache's name of the ``k``-th brought file of a kind (``first`` for the first)."""
    stem, dot, ext = first.partition(".")
    return first if k == 0 else f"{stem}-{k}{dot}{ext}"


def _build_once(folder: Path, marker: str, write: Callable[[Path], None]) -> None:
    """``write`` the files of ``folder`` (done once ``marker`` is in it) into a temporary
    sibling, renamed into place: concurrent builders never see half a folder."""
    if (folder / marker).exists():
        return
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".build-", dir=folder.parent))
    try:
        write(tmp)
        try:
            tmp.rename(folder)
        except OSError:  # another process built it first
            shutil.rmtree(tmp, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _generated_network(spec: ScenarioSpec, folder: Path) -> Path:
    """The generated road's files (``_write_network``) copied into ``folder``.  They depend on
    the road section and the kind only, not on the traffic or the seed: netconvert runs once
    per road, into ``networks/`` beside the scenarios (a new seed cost 0.16 s of netconvert)."""
    key = json.dumps([spec.kind, spec.to_dict()["road"]], sort_keys=True)
    digest = hashlib.sha256(key.encode()).hexdigest()[:16]
    cached = folder.parent / "networks" / f"{digest}-v{LAYOUT_VERSION}"
    _build_once(cached, "road.net.xml", lambda tmp: _write_network(spec, tmp))
    for path in cached.iterdir():
        shutil.copyfile(path, folder / path.name)
    return folder / "road.net.xml"


# -- network -----------------------------------------------------------------------------------


def reference_line(spec: ScenarioSpec, s: np.ndarray) -> np.ndarray:
    """Points of the road's reference line at arc lengths ``s`` (n,) -> (n, 2)."""
    theta = math.radians(spec.road.heading_deg)
    kappa = spec.road.curvature
    if abs(kappa) < 1e-9:
        return np.column_stack([s * math.cos(theta), s * math.sin(theta)])
    return np.column_stack(
        [
            (np.sin(theta + kappa * s) - math.sin(theta)) / kappa,
            (math.cos(theta) - np.cos(theta + kappa * s)) / kappa,
        ]
    )


def _netconvert(folder: Path, joints: bool = False) -> Path:
    """``road.net.xml`` from the ``road.nod.xml`` / ``road.edg.xml`` (and ``road.con.xml``, when
    there is one) in ``folder``.

    ``joints``: every junction is a joint of two edges in line.  netconvert would give each a
    junction lane 0.1 m long whose shape has no length, on which SUMO reports a crossing vehicle
    at the joint for a step: it holds its position for a tick (0.1 m lost; a full stop below
    2 m/s), which shows as a speed spike in anything derived from positions.  Such joints are
    built with no junction lanes and no junction area, so a lane ends where the next begins."""
    net = folder / "road.net.xml"
    cmd = [
        sumo_binary("netconvert"),
        "--node-files", str(folder / "road.nod.xml"),
        "--edge-files", str(folder / "road.edg.xml"),
        "--output-file", str(net),
        "--no-turnarounds", "true",
        "--offset.disable-normalization", "true",
        "--geometry.remove", "false",
        "--junctions.corner-detail", "0",
        "--no-warnings", "true",
    ]  # fmt: skip
    if joints:
        cmd += ["--no-internal-links", "true", "--junctions.minimal-shape", "true"]
    if (folder / "road.con.xml").exists():
        cmd += ["--connection-files", str(folder / "road.con.xml")]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise ScenarioError(f"netconvert failed: {res.stderr.strip().splitlines()[-1:]}")
    return net


def _write_xml(path: Path, root: ET.Element) -> None:
    """``root`` to ``path``, indented, with an XML declaration (every SUMO input we write)."""
    ET.indent(root)
    ET.ElementTree(root).write(path, encoding="UTF-8", xml_declaration=True)


def _element(tag: str, attrs: dict[str, object], *children: ET.Element) -> ET.Element:
    """``<tag>`` with ``attrs`` (values as ``str`` gives them, floats formatted by the caller)."""
    elem = ET.Element(tag, {k: str(v) for k, v in attrs.items()})
    elem.extend(children)
    return elem


def _node(nid: str, x: float, y: float) -> ET.Element:
    return _element("node", {"id": nid, "x": f"{x:.3f}", "y": f"{y:.3f}", "type": "priority"})


def _shape(pts) -> str:
    """SUMO's ``shape`` attribute: ``x,y`` pairs [m], space separated."""
    return " ".join(f"{x:.3f},{y:.3f}" for x, y in pts)


def _write_plain(folder: Path, nodes: list, edges: list, connections: list | None = None) -> None:
    """The plain-XML inputs of netconvert: nodes, edges and (optionally) connections."""
    _write_xml(folder / "road.nod.xml", _element("nodes", {}, *nodes))
    _write_xml(folder / "road.edg.xml", _element("edges", {}, *edges))
    if connections:
        _write_xml(folder / "road.con.xml", _element("connections", {}, *connections))


RAMP_ANGLE = math.radians(6.0)  # the on-ramp's angle to the road
RAMP_PARALLEL = 12.0  # [m] of the ramp, before it joins, run parallel to the road
RAMP_UPSTREAM = 40.0  # [m] of ramp behind the ego's start
ONRAMP_END_GAP = 0.5  # [m] between the car marking the acceleration lane's end and the end


def _write_onramp(spec: ScenarioSpec, folder: Path) -> Path:
    """The on-ramp network: ``up`` (``lanes`` lanes, from the road's start to the merge point
    ``ego_start``), ``acc`` (one lane more: the acceleration lane 0, ``accel_length`` long),
    ``down`` (to the road's end), and the one-lane ``ramp`` joining ``acc``'s lane 0.  The
    road's edges lay their lanes to the right of the reference line (``spreadType="right"``),
    so the through lanes stay in line where the acceleration lane is added and dropped."""
    road, n, w = spec.road, spec.road.lanes, spec.road.lane_width
    s_merge, s_end = spec.ego_start, spec.ego_start + road.accel_length
    theta = math.radians(road.heading_deg)
    c, si = math.cos(theta), math.sin(theta)

    def xy(u: float, v: float) -> tuple[float, float]:  # road frame -> world
        return u * c - v * si, u * si + v * c

    v_acc = -(n + 0.5) * w  # centre of the acceleration lane
    ramp_len = spec.ego_gap + RAMP_UPSTREAM
    drop = (ramp_len - RAMP_PARALLEL) * math.tan(RAMP_ANGLE)
    ramp_pts = [
        xy(s_merge - ramp_len, v_acc - drop), xy(s_merge - RAMP_PARALLEL, v_acc),
        xy(s_merge, v_acc),
    ]  # fmt: skip
    nodes = [
        _node(nid, x, y)
        for nid, (x, y) in (
            ("n0", xy(0.0, 0.0)), ("nm", xy(s_merge, 0.0)), ("ne", xy(s_end, 0.0)),
            ("nz", xy(road.length, 0.0)), ("nr", ramp_pts[0]),
        )
    ]  # fmt: skip
    main = {"speed": road.speed_limit, "width": w, "spreadType": "right", "priority": 3}
    edges = [
        _element("edge", {"id": "up", "from": "n0", "to": "nm", "numLanes": n, **main}),
        _element("edge", {"id": "acc", "from": "nm", "to": "ne", "numLanes": n + 1, **main}),
        _element("edge", {"id": "down", "from": "ne", "to": "nz", "numLanes": n, **main}),
        _element("edge", {
            "id": "ramp", "from": "nr", "to": "nm", "numLanes": 1, "speed": road.speed_limit,
            "width": w, "spreadType": "center", "priority": 1, "shape": _shape(ramp_pts),
        }),
    ]  # fmt: skip

    def connection(frm: str, to: str, from_lane: int, to_lane: int) -> ET.Element:
        return _element(
            "connection", {"from": frm, "to": to, "fromLane": from_lane, "toLane": to_lane}
        )

    cons = [connection("up", "acc", i, i + 1) for i in range(n)]
    cons += [connection("acc", "down", i + 1, i) for i in range(n)]
    cons.append(connection("ramp", "acc", 0, 0))
    _write_plain(folder, nodes, edges, cons)
    return _netconvert(folder)


def _write_network(spec: ScenarioSpec, folder: Path) -> Path:
    if spec.kind == "onramp":
        return _write_onramp(spec, folder)
    road = spec.road
    n_seg = max(1, round(road.length / road.segment_length))
    cuts = np.linspace(0.0, road.length, n_seg + 1)
    nodes = reference_line(spec, cuts)
    edges = []
    for i in range(n_seg):
        attrs = {
            "id": f"e{i}", "from": f"n{i}", "to": f"n{i + 1}", "numLanes": road.lanes,
            "speed": road.speed_limit, "width": road.lane_width, "spreadType": "center",
        }  # fmt: skip
        if abs(road.curvature) > 1e-9:
            n_pts = max(2, int(math.ceil((cuts[i + 1] - cuts[i]) / SHAPE_STEP)) + 1)
            s_pts = np.linspace(cuts[i], cuts[i + 1], n_pts)
            ends = [cuts[i] + SHAPE_END, cuts[i + 1] - SHAPE_END]
            attrs["shape"] = _shape(reference_line(spec, np.sort(np.concatenate([s_pts, ends]))))
        edges.append(_element("edge", attrs))
    _write_plain(folder, [_node(f"n{i}", x, y) for i, (x, y) in enumerate(nodes)], edges)
    return _netconvert(folder, joints=True)


def _expect_root(path: Path, tag: str, expected: str, what: str, whose: str) -> None:
    """``ScenarioError`` unless the XML file ``path``'s root element ``tag`` is ``expected``."""
    if tag != expected:
        raise ScenarioError(
            f"{str(path)!r} is not a SUMO {what}: its root element is <{tag}>, {whose} is "
            f"<{expected}>"
        )


def _read_net(path: Path) -> sumolib.net.Net:
    """The network at ``path``, or ``ScenarioError`` saying why it is not one."""
    try:
        _, root = next(ET.iterparse(str(path), events=("start",)))
    except (ET.ParseError, StopIteration) as exc:
        raise ScenarioError(f"cannot read network {str(path)!r}: not XML ({exc})") from None
    _expect_root(path, root.tag, "net", "network", "a network's (.net.xml, from netconvert)")
    try:
        return sumolib.net.readNet(str(path), withInternal=True)
    except KeyError as exc:  # sumolib indexes required attributes
        raise ScenarioError(
            f"{str(path)!r} is not a complete SUMO network: an element lacks the attribute "
            f"{exc.args[0]!r}"
        ) from None
    except (xml.sax.SAXParseException, SyntaxError) as exc:  # lxml and sax parse errors
        raise ScenarioError(
            f"cannot read network {str(path)!r}: truncated or not well-formed XML ({exc})"
        ) from None
    except Exception as exc:  # sumolib raises whatever the XML parser raises
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ScenarioError(f"cannot read network {str(path)!r}: {first}") from None


# -- layout ------------------------------------------------------------------------------------


def admits(lane) -> bool:
    """Whether our vehicles (SUMO's default class, ``passenger``) may use ``lane``."""
    return lane.allows(VCLASS)


def permissions(lane) -> str:
    """The classes ``lane`` admits, for a message: "bus, taxi" (at most 6 named)."""
    allowed = sorted(lane.getPermissions())
    if not allowed:
        return "no vehicle class"
    more = f" and {len(allowed) - 6} more" if len(allowed) > 6 else ""
    return ", ".join(allowed[:6]) + more


def _outgoing(lane, usable: bool = False) -> list:
    """``lane``'s connections to lanes of normal edges (not a junction's internal lanes); with
    ``usable``, only to those our cars may use."""
    return [
        c
        for c in lane.getOutgoing()
        if c.getToLane().getEdge().getFunction() != "internal"
        and (not usable or admits(c.getToLane()))
    ]


def _refuse_unusable(lane, role: str, hint: str = "") -> None:
    """``ScenarioError`` when our cars may not use ``lane`` (the ``role`` it was given for)."""
    if not admits(lane):
        raise ScenarioError(
            f"{role} lane {lane.getID()!r} does not admit passenger cars (it admits "
            f"{permissions(lane)}){hint}"
        )


def _offset(before, after) -> float:
    """Lateral distance [m] of ``after``'s start from the line through ``before``'s end, in the
    direction ``before`` ends with: 0 for a lane that goes straight on."""
    shape = before.getShape()
    (x0, y0), (x1, y1) = shape[-2], shape[-1]
    norm = math.hypot(x1 - x0, y1 - y0) or 1.0
    qx, qy = after.getShape()[0]
    return abs(((x1 - x0) * (qy - y1) - (y1 - y0) * (qx - x1)) / norm)


def _vias(net, conn) -> tuple[list, float]:
    """The junction lanes connection ``conn`` crosses on, in driving order, and the length [m]
    of those too short to draw (SUMO gives a joint of two edges a lane 0.1 m long whose shape
    has no length): they are left out of a chain and their length kept as a gap."""
    lanes, gap, via = [], 0.0, conn.getViaLaneID()
    for _ in range(16):  # a junction splits a connection at most at its internal junctions
        if not via:
            break
        lane = net.getLane(via)
        if sumolib.geomhelper.polyLength(lane.getShape()) > MIN_SHAPE:
            lanes.append(lane)
        else:
            gap += lane.getLength()
        onward = [c for c in lane.getOutgoing() if c.getToLane() is conn.getToLane()]
        via = onward[0].getViaLaneID() if onward else ""
    return lanes, gap


def _links(net, lane, forward: bool, turns: bool) -> list[tuple[object, list, float]]:
    """(lane, junction lanes between, gap [m]: :func:`_vias`) of the connections out of
    (``forward``) or into ``lane`` from or to lanes our vehicles may use: those that go on
    along the road (no turn) if there are any; else, with ``turns``, the turning ones (a ramp
    that joins at an angle)."""
    conns = lane.getOutgoing() if forward else lane.getIncomingConnections()
    straight, turning = [], []
    for c in conns:
        other = c.getToLane() if forward else c.getFromLane()
        if other.getEdge().getFunction() == "internal" or not admits(other):
            continue
        (straight if c.getDirection() in CONTINUING else turning).append((other, *_vias(net, c)))
    return straight or (turning if turns else [])


def _nearest(net, lane, forward: bool, turns: bool) -> tuple[object, list, float] | None:
    """The connected lane best aligned with ``lane`` (least lateral offset, then id)."""
    links = _links(net, lane, forward, turns)
    if not links:
        return None
    return min(
        links,
        key=lambda link: (
            _offset(lane, link[0]) if forward else _offset(link[0], lane),
            link[0].getID(),
        ),
    )


def _next_lane(net: sumolib.net.Net, lane) -> tuple[object, list, float] | None:
    """The lane that physically continues ``lane``, the junction lanes and the gap between
    (:func:`_vias`); None where ``lane`` ends.  The continuation is the best aligned lane it
    connects to without turning (a lane whose connections all turn ends the chain: a turn
    lane), and ``lane`` must in turn be the best aligned of that lane's own predecessors: where
    two lanes flow into one (a lane drop, the end of an acceleration lane), the one that goes
    straight on continues and the other ends."""
    nxt = _nearest(net, lane, forward=True, turns=False)
    if nxt is None:
        return None
    back = _nearest(net, nxt[0], forward=False, turns=True)
    return nxt if back is not None and back[0] is lane else None


def _prev_lane(net: sumolib.net.Net, lane) -> tuple[object, list, float] | None:
    """The lane that ``lane`` physically continues, as :func:`_next_lane` (upstream a turn
    counts, as where a ramp joins at an angle); None where it starts (a lane added along the
    road)."""
    prev = _nearest(net, lane, forward=False, turns=True)
    if prev is None:
        return None
    ahead = _nearest(net, prev[0], forward=True, turns=True)
    return prev if ahead is not None and ahead[0] is lane else None


def _why_it_ends(net, lane) -> str:
    """Why the chain of lanes ends with ``lane``: for a message."""
    conns = _outgoing(lane)
    if not conns:
        return "it has no connection onward"
    usable = _outgoing(lane, usable=True)
    if not usable:
        return "it connects only to lanes passenger cars may not use"
    onward = _nearest(net, lane, forward=True, turns=False)
    if onward is None:
        names = {"l": "left", "r": "right", "t": "round"}
        turns = {names.get(c.getDirection(), c.getDirection()) for c in usable}
        return "its connections all turn " + " or ".join(sorted(turns))
    return f"it merges into lane {onward[0].getID()!r}, which continues another lane"


def _follow(net, lane, upstream: float, downstream: float) -> tuple[list, list]:
    """The chain of lanes through ``lane``: ``upstream`` m back, ``downstream`` m on, each
    lane the physical continuation of the one before (:func:`_next_lane`), with the junction
    lanes between them, so that the chain runs where its drivers do.

    Returns the lanes in driving order and the gaps [m] between consecutive lanes (a junction
    lane too short to draw, else 0).
    """
    lanes, gaps = [lane], []
    seen = {lane.getEdge().getID()}
    back = 0.0
    while back < upstream:
        prev = _prev_lane(net, lanes[0])
        if prev is None or prev[0].getEdge().getID() in seen:
            break
        before, vias, gap = prev
        lanes[:0] = [before, *vias]
        gaps[:0] = [0.0] * len(vias) + [gap]
        seen.add(before.getEdge().getID())
        back += before.getLength() + gap + sum(v.getLength() for v in vias)
    ahead = 0.0
    while ahead < downstream:
        nxt = _next_lane(net, lanes[-1])
        if nxt is None or nxt[0].getEdge().getID() in seen:
            break
        after, vias, gap = nxt
        gaps += [0.0] * len(vias) + [gap]
        lanes += [*vias, after]
        seen.add(after.getEdge().getID())
        ahead += after.getLength() + gap + sum(v.getLength() for v in vias)
    return lanes, gaps


def _chain(lanes: list, gaps: list[float]) -> dict:
    offsets, s = [], 0.0
    for k, lane in enumerate(lanes):
        offsets.append(s)
        s += lane.getLength() + (gaps[k] if k < len(gaps) else 0.0)
    return {
        "lanes": [lane.getID() for lane in lanes],
        "offsets": offsets,
        "length": offsets[-1] + lanes[-1].getLength(),
        "lengths": [lane.getLength() for lane in lanes],
        "edges": [lane.getEdge().getID() for lane in lanes],
    }


def _routes(net, chains: list[dict]) -> None:
    """Each chain's ``route``: its edges, then where the chain ends before the road does, what a
    driver on it does next: where its last lane connects to the edge another chain goes on
    along (a lane drop), or has no connection at all, that chain's edges from there (the
    driver changes lanes before the end); where it only connects elsewhere (a turn lane), that
    connection's edge (the driver turns off)."""
    base = [[e for e in c["edges"] if not is_internal(e)] for c in chains]
    onward = [
        [c.getToLane().getEdge().getID() for c in _outgoing(net.getLane(chain["lanes"][-1]), True)]
        for chain in chains
    ]
    routes = [list(b) for b in base]
    # Each pass rebuilds every route from the others' latest ones, so a chain that goes on
    # along one that itself goes on gets the whole way; routes only grow, so this settles.
    for _ in range(len(chains) + 1):
        new = []
        for i, edges in enumerate(base):
            route, last = list(edges), edges[-1]
            for j in sorted(range(len(chains)), key=lambda j: (abs(j - i), j)):
                if j == i or last not in routes[j][:-1]:
                    continue
                k = routes[j].index(last)
                if not onward[i] or routes[j][k + 1] in onward[i]:
                    route += routes[j][k + 1 :]
                    break
            else:
                if onward[i]:
                    route.append(onward[i][0])
            new.append(route)
        if new == routes:
            break
        routes = new
    for chain, route in zip(chains, routes, strict=True):
        chain["route"] = route


def _layout(spec: ScenarioSpec, net_path: Path) -> dict:
    """Chains, ego, broken car and goal of ``spec`` on the network at ``net_path``."""
    net = _read_net(net_path)
    onramp = spec.kind == "onramp"  # generated only: a brought network is a closure
    if spec.net_file:
        lane_id, closure_local = spec.closed_lane_id, spec.closure_pos
    elif onramp:
        lane_id = "acc_0"
    else:
        lane_id, closure_local = f"e0_{spec.closed_lane}", spec.ego_start + spec.ego_gap
    closed = _lane(net, lane_id, net_path)
    if onramp:  # the standing car marks the acceleration lane's end
        closure_local = closed.getLength() - VEHICLE_LENGTH / 2 - ONRAMP_END_GAP
    if spec.net_file and closure_local > closed.getLength():
        raise ScenarioError(
            f"closure position {closure_local} m is past the end of lane {lane_id!r} "
            f"({closed.getLength():.1f} m)" + _closure_range_hint(net_path, lane_id, spec)
        )
    # Generated: the whole road from its start.  Brought: room for the queue behind the ego.
    # (at least the traffic's window, ego_start behind the ego's start and road.length -
    # ego_start ahead of it)
    upstream = 1e9 if not spec.net_file else spec.ego_gap + max(150.0, spec.ego_start)
    downstream = (
        1e9
        if not spec.net_file
        else max(spec.goal_offset + 150.0, spec.road.length - spec.ego_start)
    )
    if not spec.net_file:
        closure_local = _walk(net, closed, closure_local)
        closed, closure_local = closure_local
    cars = [ln.getID() for ln in closed.getEdge().getLanes() if admits(ln)]
    _refuse_unusable(
        closed, "closed",
        f": close a lane our cars may use (on this edge: {', '.join(cars)})"
        if cars else ": close a lane our cars may use",
    )  # fmt: skip
    # The parallel lanes: those next to the closed lane, on its edge, that our cars may use.
    road = closed.getEdge().getLanes()
    lo = hi = closed.getIndex()
    while lo > 0 and admits(road[lo - 1]):
        lo -= 1
    while hi < len(road) - 1 and admits(road[hi + 1]):
        hi += 1
    src_index = closed.getIndex() - lo
    if spec.net_file:
        if spec.target_lane_id:
            target = _lane(net, spec.target_lane_id, net_path)
            if target.getEdge() is not closed.getEdge():
                raise ScenarioError(
                    f"target lane {spec.target_lane_id!r} is not on the edge of {lane_id!r}"
                )
            _refuse_unusable(target, "target")
            tgt_index = target.getIndex() - lo
        else:
            tgt_index = src_index + 1
    else:
        tgt_index = spec.resolved_target_lane - lo
    if not 0 <= tgt_index <= hi - lo or abs(tgt_index - src_index) != 1:
        beside = closed.getIndex() + (tgt_index - src_index)
        raise ScenarioError(_no_target_message(net, closed, beside, net_path))
    # Every lane followed through its own connections: one chain per physical lane.
    chains = [_chain(*_follow(net, ln, upstream, downstream)) for ln in road[lo : hi + 1]]
    _routes(net, chains)
    src = chains[src_index]
    lane_start = src["offsets"][src["lanes"].index(closed.getID())]
    closure_s = lane_start + closure_local
    ego_s = (lane_start if onramp else closure_s) - spec.ego_gap
    if ego_s < VEHICLE_LENGTH:
        raise ScenarioError(
            f"the ego would start {ego_s:.1f} m along the source chain: move the closure "
            f"downstream or shorten scenario.ego_gap"
            + (_closure_range_hint(net_path, lane_id, spec) if spec.net_file else "")
        )
    tgt = chains[tgt_index]
    # The goal: goal_offset ahead of the ego's start; on a ramp, as far past the lane's end as
    # that would be past a closure's broken car.
    anchor = _xy_on_chain(net, src, closure_s if onramp else ego_s)
    ahead = spec.goal_offset - spec.ego_gap if onramp else spec.goal_offset

    def goal_on(chain: dict) -> float:
        return _project_on_chain(net, chain, anchor) + ahead

    goal_s = goal_on(tgt)
    if goal_s > tgt["length"] - 1.0:
        other = 2 * src_index - tgt_index  # the neighbour on the other side
        better = None
        if spec.net_file and 0 <= other < len(chains):
            if goal_on(chains[other]) <= chains[other]["length"] - 1.0:
                better = road[lo + other].getID()
        raise ScenarioError(_short_target_message(net, spec, tgt, better))
    goal_xy = _xy_on_chain(net, tgt, goal_s)
    if spec.net_file:
        # Traffic only where the scenario plays, however far the chains run on (a motorway's
        # lanes may go on for kilometres): the generated road's stretch, ego_start metres
        # behind the ego's start to road.length - ego_start ahead of it, on every chain.
        start = _xy_on_chain(net, src, ego_s)
        for chain in chains:
            at = _project_on_chain(net, chain, start)
            chain["window"] = [
                max(0.0, at - spec.ego_start),
                min(chain["length"], at + spec.road.length - spec.ego_start),
            ]
    return {
        "net_file": str(net_path.resolve()),
        "route_edges": src["route"],  # the source chain's, as layout.json always had them
        "chains": chains,
        "source_index": src_index,
        "target_index": tgt_index,
        "lane_width": float(np.mean([net.getLane(ln).getWidth() for ln in src["lanes"]])),
        "ego_s": ego_s,
        "broken_s": closure_s,
        "closure_lane": closed.getID(),
        "goal_s": goal_s,
        "goal_xy": [float(goal_xy[0]), float(goal_xy[1])],
    }


def _no_target_message(net, closed, beside: int, net_path: Path) -> str:
    """Why ``closed`` has no target lane at index ``beside`` of its edge, with the edge's lanes
    and, on a one-lane edge, where along the road a wider one is."""
    road = closed.getEdge().getLanes()
    why = (
        f": lane {road[beside].getID()!r} admits {permissions(road[beside])}"
        if 0 <= beside < len(road) and not admits(road[beside])
        else ""
    )
    on_edge = ", ".join(
        f"{ln.getID()} ({'cars' if admits(ln) else permissions(ln)})" for ln in road
    )
    return (
        f"lane {closed.getID()!r} has no neighbouring target lane at index {beside}{why}; the "
        f"lanes of its edge, right to left: {on_edge}" + _wider_edge_hint(net, closed, net_path)
    )


def _closure_range_hint(net_path: Path, lane_id: str, spec: ScenarioSpec) -> str:
    """The closure positions ``cosim lanes`` finds for ``lane_id`` (towards each neighbour),
    for a message; "" if it finds none."""
    from sumo_scenarios.lanes import closure_lanes  # lanes builds on this module

    edge = lane_id.rsplit("_", 1)[0]
    try:
        rows = closure_lanes(net_path, edge, spec)
    except ScenarioError:
        return ""
    ranges = [
        f"towards {row[side]['lane']} {row[side]['closure_pos_m'][0]:g}-"
        f"{row[side]['closure_pos_m'][1]:g} m"
        for row in rows if row["lane"] == lane_id
        for side in ("left", "right") if row.get(side) and row[side]["usable"]
    ]  # fmt: skip
    return f"; valid --closure-pos on {lane_id!r}: {', '.join(ranges)}" if ranges else ""


def _wider_edge_hint(net, lane, net_path: Path, ahead: float = 2000.0) -> str:
    """Where ``lane``'s edge has no second car lane: the nearest edge along its chain (ahead,
    then behind) that has, for a message; "" if none within ``ahead`` metres."""
    if sum(map(admits, lane.getEdge().getLanes())) >= 2:
        return ""
    lanes, _ = _follow(net, lane, ahead, ahead)
    k = lanes.index(lane)
    for other in (*lanes[k + 1 :], *reversed(lanes[:k])):
        if not is_internal(other.getID()) and sum(map(admits, other.getEdge().getLanes())) >= 2:
            e = other.getEdge().getID()
            return (
                f"; edge {lane.getEdge().getID()!r} has one lane for cars, edge {e!r} along the "
                f"road has more (cosim lanes {str(net_path)!r} --edge={e})"
            )
    return ""


def _short_target_message(net, spec: ScenarioSpec, chain: dict, better: str | None) -> str:
    """Why the goal is out of reach of the target lane's ``chain``, and what would do."""
    last = net.getLane(chain["lanes"][-1])
    text = (
        f"the goal ({spec.goal_offset} m ahead of the ego) lies past the end of the target "
        f"lane: its chain of lanes ends on edge {last.getEdge().getID()!r}, where lane "
        f"{last.getID()!r} does not continue the road ({_why_it_ends(net, last)})"
    )
    if better:
        return text + f"; lane {better!r}, on the other side, reaches it (--target-lane {better})"
    return text + "; shorten scenario.goal_offset or close another lane"


def _walk(net, lane, pos: float) -> tuple[object, float]:
    """(lane, local pos) ``pos`` metres along the chain starting at ``lane``."""
    while pos > lane.getLength():
        nxt = _next_lane(net, lane)
        if nxt is None:
            raise ScenarioError(f"position {pos} m runs past the end of lane {lane.getID()!r}")
        after, vias, gap = nxt
        pos -= lane.getLength() + gap + sum(v.getLength() for v in vias)
        lane = after
    return lane, max(pos, 0.0)


def _lane(net, lane_id: str, net_path: Path):
    """The sumolib lane ``lane_id``, or ``ScenarioError`` naming it."""
    edge_id, sep, index = lane_id.rpartition("_")
    if lane_id.startswith(":"):  # SUMO names a junction's internal lanes ":junction_..."
        raise ScenarioError(
            f"lane {lane_id!r} is an internal lane of junction {lane_id[1:].split('_')[0]!r} "
            "(a connection across it); name a lane of a normal edge"
        )
    if net.hasEdge(lane_id):  # an edge id where a lane id belongs: name its lanes
        lanes = [ln.getID() for ln in net.getEdge(lane_id).getLanes()]
        raise ScenarioError(
            f"{lane_id!r} is an edge of {str(net_path)!r}, not a lane; its lanes, right to "
            f"left: {', '.join(lanes)} (cosim lanes {str(net_path)!r} --edge={lane_id} "
            "lists what each admits and where it leads)"
        )
    if not sep or not index.isdigit() or not net.hasEdge(edge_id):
        raise ScenarioError(f"lane {lane_id!r} is not in network {str(net_path)!r}")
    lanes = {ln.getID(): ln for ln in net.getEdge(edge_id).getLanes()}
    if lane_id not in lanes:
        raise ScenarioError(f"lane {lane_id!r} is not in network {str(net_path)!r}")
    return lanes[lane_id]


def _shape_scale(lane) -> float:
    """Shape length / lane length: SUMO positions count along the edge's length, which on a bend
    differs from the drawn length of an inner or outer lane."""
    return sumolib.geomhelper.polyLength(lane.getShape()) / max(lane.getLength(), 1e-9)


def _xy_on_chain(net, chain: dict, s: float) -> tuple[float, float]:
    lane_id, pos = LaneChain.from_layout(chain).locate(s)
    lane = net.getLane(lane_id)
    pos = min(max(pos, 0.0), lane.getLength()) * _shape_scale(lane)
    return sumolib.geomhelper.positionAtShapeOffset(lane.getShape(), pos)


def _project_on_chain(net, chain: dict, xy) -> float:
    """Chain position (SUMO lane coordinates) of the point of ``chain`` nearest to ``xy``."""
    best = (math.inf, 0.0)
    for lane_id, off in zip(chain["lanes"], chain["offsets"], strict=True):
        lane = net.getLane(lane_id)
        shape = lane.getShape()
        pos = sumolib.geomhelper.polygonOffsetWithMinimumDistanceToPoint(
            xy, shape, perpendicular=False
        )
        dist = sumolib.geomhelper.distance(xy, sumolib.geomhelper.positionAtShapeOffset(shape, pos))
        if dist < best[0]:
            best = (dist, off + pos / _shape_scale(lane))
    return best[1]


# -- routes ------------------------------------------------------------------------------------


def _driver_params(spec: ScenarioSpec, rng: np.random.Generator) -> dict[str, float]:
    """One background driver's parameters (paper Table II)."""
    t = spec.traffic
    return {
        "maxSpeed": rng.uniform(t.desired_speed_min, t.desired_speed_max),
        "tau": rng.uniform(t.headway * (1 - t.headway_spread), t.headway * (1 + t.headway_spread)),
        "accel": rng.uniform(2.5, 3.5),
        "decel": rng.uniform(1.5, 2.5),
        "delta": rng.uniform(3.5, 4.5),
        "minGap": rng.uniform(1.0, 3.0),
        "eta_c": rng.uniform(t.eta_c_min, t.eta_c_max),
        "eta_p": rng.uniform(t.eta_p_min, t.eta_p_max),
    }


def _route_edges(chain: dict, lane_id: str) -> str:
    """The route of a vehicle that departs on ``lane_id`` of ``chain``: the chain's route from
    that lane's edge on."""
    edges = chain["route"]
    return " ".join(edges[edges.index(_edge_of(lane_id)) :])


def _edge_of(lane_id: str) -> str:
    """The edge of lane ``<edge>_<index>``."""
    return lane_id.rsplit("_", 1)[0]


def _lane_index(lane_id: str) -> str:
    """A lane's index on its edge, from SUMO's lane id ``<edge>_<index>``."""
    return lane_id.rsplit("_", 1)[1]


def _ego_route(layout: dict, lane_id: str) -> str:
    """The ego's route: along the source chain from ``lane_id`` to the closure's edge, then on
    along the target chain to its end (where the goal is, whatever the closed lane does)."""
    src = layout["chains"][layout["source_index"]]
    tgt = layout["chains"][layout["target_index"]]
    closure_edge = _edge_of(layout["closure_lane"])
    start = src["route"].index(_edge_of(lane_id))
    head = src["route"][start : src["route"].index(closure_edge) + 1]
    return " ".join(head + tgt["route"][tgt["route"].index(closure_edge) + 1 :])


def _write_routes(spec: ScenarioSpec, layout: dict, path: Path) -> int:
    """Write the routes file; returns the number of background vehicles."""
    rng = np.random.default_rng([spec.seed, 0x5EED])
    t = spec.traffic
    chains = [LaneChain.from_layout(c) for c in layout["chains"]]
    src = layout["source_index"]
    # SUMO's lane-change model switched off (traffic.lane_changes = false)
    lc_off = {} if t.lane_changes else dict.fromkeys(LC_OFF, "0")
    types, vehicles = [], []  # vehicles: (depart, element)

    def add_vehicle(vid: str, lane_idx: int, depart: float, s: float | None) -> None:
        """A driver placed at chain arc length ``s`` at t = 0, or (None) entering the chain
        at its window's start when there is room."""
        p = _driver_params(spec, rng)
        types.append(_element("vType", {
            "id": f"{vid}_t", "carFollowModel": "IDM", "length": VEHICLE_LENGTH,
            "width": VEHICLE_WIDTH, **{k: f"{p[k]:.4f}" for k in VTYPE_PARAMS},
            "emergencyDecel": 9, "speedDev": 0, "latAlignment": "center", **lc_off,
        }))  # fmt: skip
        chain = chains[lane_idx]
        if s is None and windows[lane_idx][0] <= 0.0:  # upstream inflow: at the chain's start
            lane_id, pos, extra = chain.lane_ids[0], "base", {"departSpeed": "max"}
        elif s is None:  # at the window's start, inside the chain
            lane_id, local = chain.locate(windows[lane_idx][0] + VEHICLE_LENGTH, normal=True)
            pos, extra = f"{local:.3f}", {"departSpeed": "max"}
        else:
            lane_id, local = chain.locate(centre_to_front_lane_pos(s, VEHICLE_LENGTH), normal=True)
            speed = min(t.speed, p["maxSpeed"])
            pos, extra = f"{local:.3f}", {"departSpeed": f"{speed:.4f}", "insertionChecks": "none"}
        route = _route_edges(layout["chains"][lane_idx], lane_id)
        vehicles.append((depart, _element(
            "vehicle",
            {"id": vid, "type": f"{vid}_t", "depart": f"{depart:.2f}",
             "departLane": _lane_index(lane_id), "departPos": pos, **extra},
            _element("route", {"edges": route}),
            *(_element("param", {"key": k, "value": f"{p[k]:.4f}"}) for k in ("eta_c", "eta_p")),
        )))  # fmt: skip

    # [m] the stretch of each chain that gets traffic (a brought network's window; the whole
    # of a generated road)
    windows = [c.get("window", [0.0, c["length"]]) for c in layout["chains"]]
    count = 0
    for lane_idx, chain in enumerate(chains):
        closed = lane_idx == src
        if (closed and not t.closed_lane_vehicles) or spec.routes_file:
            continue
        mean_gap = t.closed_lane_gap if closed else t.mean_gap
        lo, hi = windows[lane_idx]
        # Closed lane: only behind the ego's start, so the ego is not boxed in at t = 0.
        s_hi = layout["ego_s"] - VEHICLE_LENGTH - mean_gap if closed else chain.length - EDGE_MARGIN
        s_hi = min(s_hi, hi - EDGE_MARGIN)
        s = s_hi - VEHICLE_LENGTH / 2 - rng.uniform(0.0, mean_gap)
        while s > lo + EDGE_MARGIN + VEHICLE_LENGTH / 2:
            add_vehicle(f"bg{count}", lane_idx, 0.0, s)
            count += 1
            s -= VEHICLE_LENGTH + max(MIN_GAP_PLACED, rng.normal(mean_gap, t.gap_std))
        interval = (mean_gap + VEHICLE_LENGTH) / max(t.speed, 0.5)
        depart = interval
        while depart < INFLOW_DURATION:
            add_vehicle(f"bg{count}", lane_idx, depart, None)
            count += 1
            depart += interval

    ego_lane, ego_pos = chains[src].locate(
        centre_to_front_lane_pos(layout["ego_s"], VEHICLE_LENGTH), normal=True
    )
    br_lane, br_pos = chains[src].locate(
        centre_to_front_lane_pos(layout["broken_s"], VEHICLE_LENGTH), normal=True
    )
    ego_speed = t.speed if spec.ego_speed < 0 else spec.ego_speed
    # with a later begin, the broken car stands from SUMO's start and the ego departs at begin
    vehicles.append((spec.warmup_begin, _element(
        "vehicle",
        {"id": BROKEN_ID, "type": "broken_t", "depart": f"{spec.warmup_begin:.2f}",
         "departLane": _lane_index(br_lane), "departPos": f"{br_pos:.3f}", "departSpeed": 0,
         "insertionChecks": "none"},
        _element("route", {"edges": _route_edges(layout["chains"][src], br_lane)}),
        _element("stop", {"lane": br_lane, "endPos": f"{br_pos:.3f}", "duration": 1000000}),
    )))  # fmt: skip
    vehicles.append((spec.begin, _element(
        "vehicle",
        {"id": EGO_ID, "type": "ego_t", "depart": f"{spec.begin:.2f}",
         "departLane": _lane_index(ego_lane), "departPos": f"{ego_pos:.3f}",
         "departSpeed": f"{ego_speed:.4f}", "insertionChecks": "none"},
        _element("route", {"edges": _ego_route(layout, ego_lane)}),
    )))  # fmt: skip
    vehicles.sort(key=lambda v: v[0])  # SUMO reads route files in departure order
    static_types = [
        _element("vType", {
            "id": "ego_t", "length": VEHICLE_LENGTH, "width": VEHICLE_WIDTH,
            "maxSpeed": f"{EGO_MAX_SPEED:g}", "accel": 3, "decel": 5, "emergencyDecel": 9,
            "minGap": 1, "latAlignment": "center", "color": "0,200,0",
        }),
        _element("vType", {
            "id": "broken_t", "length": VEHICLE_LENGTH, "width": VEHICLE_WIDTH, "maxSpeed": 1,
            "color": "40,40,40",
        }),
    ]  # fmt: skip
    routes = _element(
        "routes",
        {"xmlns:xsi": "http://www.w3.org/2001/XMLSchema-instance",
         "xsi:noNamespaceSchemaLocation": "http://sumo.dlr.de/xsd/routes_file.xsd"},
        *static_types, *types, *(v[1] for v in vehicles),
    )  # fmt: skip
    _write_xml(path, routes)
    return count


def _inflate(path: Path, out: Path, limit: int, what: str = "network") -> Path:
    """``path`` (gzip) decompressed into ``out``; ``ScenarioError`` beyond ``limit`` bytes (a
    gzip bomb) or for a file that is not gzip (``what`` names it)."""
    try:
        with gzip.open(path, "rb") as src, open(out, "wb") as dst:
            size = 0
            while chunk := src.read(1 << 20):
                size += len(chunk)
                if size > limit:
                    raise ScenarioError(
                        f"{what} {str(path)!r} decompresses to more than {limit >> 20} MiB; refused"
                    )
                dst.write(chunk)
    except (OSError, EOFError, zlib.error) as exc:
        raise ScenarioError(f"cannot read {what} {str(path)!r}: not gzip ({exc})") from None
    return out


def _write_all(spec: ScenarioSpec, folder: Path) -> None:
    if spec.net_file.endswith(".gz"):  # SUMO and sumolib read the plain copy in the cache
        net = _inflate(Path(spec.net_file), folder / INFLATED_NET, MAX_NET_BYTES)
    else:
        net = Path(spec.net_file) if spec.net_file else _generated_network(spec, folder)
    layout = _layout(spec, net)
    if net.parent == folder:  # the build folder is renamed into the cache: a relative name
        layout["net_file"] = net.name
    departing = 0  # vehicles of the brought demand in its first hour, over all its files
    sumo_net = _read_net(net) if spec.route_paths else None
    for k, path in enumerate(spec.route_paths):  # the user's demand, checked, beside ours
        copy = _copy_brought(path, folder / _copy_name(DEMAND, k), "routes file")
        departing += _check_demand(copy, sumo_net, path)
        _bound_demand(departing, spec.max_demand, spec.route_paths)
    for k, path in enumerate(spec.additional_paths):  # SUMO checks what they hold
        _copy_brought(path, folder / _copy_name(ADDITIONAL, k), "additional file")
    if spec.route_paths:
        layout["demand"] = [str(Path(p).resolve()) for p in spec.route_paths]
    if spec.additional_paths:
        layout["additional"] = [str(Path(p).resolve()) for p in spec.additional_paths]
    layout["background_vehicles"] = _write_routes(spec, layout, folder / "traffic.rou.xml")
    layout["spec"] = spec.to_dict()
    (folder / "layout.json").write_text(json.dumps(layout, indent=1))


DEMAND_WINDOW = 3600.0  # [s] the first hour of a brought demand, which max_demand bounds


def _copy_brought(path: str, copy: Path, what: str) -> Path:
    """A user's file copied into the cache as ``copy`` (a ``.gz`` one decompressed, as SUMO
    would read it), or ``ScenarioError`` naming it (``what`` it is) when it cannot be read."""
    if not Path(path).is_file():
        raise ScenarioError(f"{what} {path!r} does not exist")
    if path.endswith(".gz"):
        return _inflate(Path(path), copy, MAX_NET_BYTES, what)
    shutil.copyfile(path, copy)
    return copy


def _check_demand(path: Path, net, name: str | None = None) -> float:
    """The number of vehicles the routes file ``path`` departs in its first ``DEMAND_WINDOW``
    seconds (:func:`demand_in_window`), or ``ScenarioError`` naming what in it SUMO would refuse
    on ``net``: not a routes file, an id of ours (``EGO_ID``, ``BROKEN_ID``), an edge not in the
    network.  The messages name the user's file ``name`` (its plain copy ``path`` is read)."""
    shown = Path(name or path)
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise ScenarioError(f"cannot read routes file {str(shown)!r}: {exc}") from None
    _expect_root(shown, root.tag, "routes", "routes file", "a routes file's")
    for el in root.iter():
        if el.tag in ("vehicle", "flow", "trip") and el.get("id") in (EGO_ID, BROKEN_ID):
            raise ScenarioError(
                f"routes file {str(shown)!r} has a {el.tag} {el.get('id')!r}: that id is the "
                "scenario's own, rename it"
            )
        edges = (el.get("edges") or "").split() + [el.get(a) for a in ("from", "to", "via")]
        for edge in filter(None, edges):
            for e in edge.split():
                if not net.hasEdge(e):
                    raise ScenarioError(
                        f"routes file {str(shown)!r}: edge {e!r} (in a <{el.tag}>) is not in "
                        "the network"
                    )
    return demand_in_window(root, DEMAND_WINDOW)


def _bound_demand(count: float, max_demand: int, paths: list[str]) -> None:
    """``ScenarioError`` when the brought demand departs more than ``max_demand`` vehicles in
    its first hour: SUMO would hold them all in memory as pending insertions."""
    if count > max_demand:
        files = " and ".join(repr(p) for p in paths)
        raise ScenarioError(
            f"routes file {files} departs about {count:.3g} vehicles in its first "
            f"{DEMAND_WINDOW:.0f} s, more than scenario.max_demand = {max_demand} (raise it "
            "with --set scenario.max_demand=N if the machine can hold them)"
        )


def _number(el, name: str, default: float) -> float:
    try:
        value = float(el.get(name, default))
    except (TypeError, ValueError):
        return default  # SUMO itself refuses the file then, with its reason
    return value if math.isfinite(value) else default


def first_departure(root) -> float:
    """The earliest departure [s] the routes ``root`` schedules (a vehicle's ``depart``, a
    flow's ``begin``); inf when it schedules none."""
    times = [
        _number(el, "begin" if el.tag == "flow" else "depart", 0.0)
        for el in root.iter()
        if el.tag in ("vehicle", "trip", "person", "flow")
        and el.get("depart") not in ("triggered", "containerTriggered")
    ]  # fmt: skip
    return min(times, default=math.inf)


def demand_in_window(root, window: float) -> float:
    """How many vehicles the routes ``root`` departs in [0, ``window``] s: one per
    ``<vehicle>`` / ``<trip>`` / ``<person>`` departing in it, and per ``<flow>`` its share of
    the window (``number`` spread over [begin, end], or ``vehsPerHour`` / ``perHour``,
    ``period``, ``probability`` per second over its overlap with the window; SUMO's default
    end, 24 h)."""
    total = 0.0
    for el in root.iter():
        if el.tag in ("vehicle", "trip", "person"):
            depart = (
                _number(el, "depart", 0.0) if el.get("depart") not in (None, "triggered") else 0.0
            )
            total += depart <= window
        elif el.tag == "flow":
            begin, end = _number(el, "begin", 0.0), _number(el, "end", 86400.0)
            overlap = max(0.0, min(end, window) - max(begin, 0.0))
            if el.get("number") is not None:
                span = max(end - begin, 1e-9)
                total += _number(el, "number", 0.0) * min(1.0, overlap / span)
            elif el.get("vehsPerHour") is not None or el.get("perHour") is not None:
                rate = _number(el, "vehsPerHour", _number(el, "perHour", 0.0))
                total += rate * overlap / 3600.0
            elif el.get("period") is not None:
                total += overlap / max(_number(el, "period", 1.0), 1e-9)
            elif el.get("probability") is not None:
                total += overlap * min(max(_number(el, "probability", 0.0), 0.0), 1.0)
    return total


def validate_xml(path: Path, schema: str) -> None:
    """Validate ``path`` against SUMO's XML schema ``schema`` (e.g. ``"net_file.xsd"``).

    Raises ``ScenarioError`` with the first schema violation.
    """
    from lxml import etree

    xsd = Path(sumo.SUMO_HOME) / "data" / "xsd" / schema
    parser = etree.XMLParser(resolve_entities=False)
    schema_doc = etree.XMLSchema(etree.parse(str(xsd), parser))
    doc = etree.parse(str(path), parser)
    if not schema_doc.validate(doc):
        raise ScenarioError(f"{path} violates {schema}: {schema_doc.error_log.last_error}")


__all__ = [
    "BROKEN_ID",
    "EGO_ID",
    "LaneChain",
    "ScenarioError",
    "ScenarioFiles",
    "build",
    "reference_line",
    "sumo_binary",
    "validate_xml",
]
