"""Which lanes of a brought network a closure can use (``cosim lanes``).

For a lane ``L`` that our cars (SUMO's ``passenger`` class) may use, on an edge with another
such lane beside it, each neighbour ``N`` (right and left) is a possible target lane.  The
scenario puts the ego ``ego_gap`` metres behind the broken car (at ``closure_pos`` along
``L``) and the goal ``goal_offset`` metres ahead of the ego, on the target lane's chain (the
lanes that physically continue it, :func:`sumo_scenarios.generator._follow`).  So a closure of
``L`` towards ``N`` works for the positions ``closure_pos`` in ``[pos_min, pos_max]``:

    pos_min = max(0, ego_gap + VEHICLE_LENGTH - upstream(L))
    pos_max = min(length(L), reach(N) - (goal_offset - ego_gap) - 1)

with ``upstream(L)`` [m] the length of ``L``'s chain before it and ``reach(N)`` [m] how far
``N``'s chain runs on from its start (followed up to ``REACH`` metres).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import sumolib

from sumo_scenarios.generator import (
    INFLATED_NET,
    MAX_NET_BYTES,
    ScenarioError,
    _chain,
    _follow,
    _inflate,
    _read_net,
    _why_it_ends,
    admits,
    permissions,
)
from sumo_scenarios.length_map import disagrees
from sumo_scenarios.spec import VEHICLE_LENGTH, ScenarioSpec

REACH = 2000.0  # [m] how far a neighbour's chain is followed


def _neighbour(net, lane, n_lane, upstream: float, spec: ScenarioSpec) -> dict:
    """What closing ``lane`` towards its neighbour ``n_lane`` allows."""
    out = {"lane": n_lane.getID(), "admits": permissions(n_lane)}
    if not admits(n_lane):
        out["usable"] = False
        out["why"] = f"it does not admit passenger cars (it admits {permissions(n_lane)})"
        return out
    lanes, gaps = _follow(net, n_lane, 0.0, REACH)
    reach = _chain(lanes, gaps)["length"]
    lo = max(0.0, spec.ego_gap + VEHICLE_LENGTH - upstream)
    hi = min(lane.getLength(), reach - (spec.goal_offset - spec.ego_gap) - 1.0)
    out["reach_m"] = round(reach, 1)
    out["usable"] = lo <= hi
    if lo <= hi:
        out["closure_pos_m"] = [round(lo, 1), round(hi, 1)]
    elif lo > lane.getLength():
        out["why"] = (
            f"the road before it is {upstream:.0f} m long: the ego, scenario.ego_gap "
            f"{spec.ego_gap:g} m behind the broken car, would start before it"
        )
    else:
        out["why"] = (
            f"its lanes end {reach:.0f} m on, short of the goal (lane {lanes[-1].getID()!r}: "
            f"{_why_it_ends(net, lanes[-1])})"
        )
    return out


def closure_lanes(net_path: Path, edge: str | None = None, spec: ScenarioSpec | None = None):
    """Every lane a closure could use (or those of ``edge``): one dict per lane, ``lane``,
    ``edge``, ``length_m``, ``shape_m`` (the mean drawn length of the edge's lanes), ``admits``
    (its vehicle classes), ``right`` and ``left`` (the
    neighbours, each with ``usable`` and ``closure_pos_m`` [m] or ``why`` not), in edge order.
    ``spec`` gives ``ego_gap`` and ``goal_offset`` (the defaults if None).  ``ScenarioError``
    for an unreadable network or an unknown edge."""
    net = _read_plain_net(Path(net_path))
    spec = spec or ScenarioSpec()
    if edge is not None:
        if not net.hasEdge(edge):
            raise ScenarioError(f"edge {edge!r} is not in network {str(net_path)!r}")
        edges = [net.getEdge(edge)]
    else:
        edges = sorted(
            (e for e in net.getEdges() if e.getFunction() != "internal"), key=lambda e: e.getID()
        )
    rows = []
    for e in edges:
        lanes = e.getLanes()
        if edge is None and sum(map(admits, lanes)) < 2:
            continue  # nowhere to change to
        # the edge's lanes' mean drawn length: a bend's inner and outer lanes average out
        drawn = sum(sumolib.geomhelper.polyLength(ln.getShape()) for ln in lanes) / len(lanes)
        for lane in lanes:
            row = {"lane": lane.getID(), "edge": e.getID(), "length_m": round(lane.getLength(), 1),
                   "shape_m": round(drawn, 1), "speed_m_s": round(lane.getSpeed(), 2),
                   "admits": permissions(lane), "usable": admits(lane)}  # fmt: skip
            if admits(lane):
                chain_lanes, gaps = _follow(net, lane, spec.ego_gap + 150.0, 0.0)
                upstream = _chain(chain_lanes, gaps)["offsets"][-1]
                k = lane.getIndex()
                for side, j in (("right", k - 1), ("left", k + 1)):
                    if 0 <= j < len(lanes):
                        row[side] = _neighbour(net, lane, lanes[j], upstream, spec)
            rows.append(row)
    return rows


def rank(row: dict) -> tuple:
    """Sort key of a lane for a closure, best first: usable with a usable target lane, then the
    faster road (its speed limit: a motorway before a side street), then the longer reach of
    the target lane's chain and the wider range of closure positions."""
    targets = [row[s] for s in ("right", "left") if row.get(s) and row[s]["usable"]]
    if not row["usable"] or not targets:
        return (1, 0.0, 0.0, 0.0)
    best = max(targets, key=lambda n: (n["reach_m"], n["closure_pos_m"][1] - n["closure_pos_m"][0]))
    width = best["closure_pos_m"][1] - best["closure_pos_m"][0]
    return (0, -row.get("speed_m_s", 0.0), -best["reach_m"], -width)


def format_lanes(rows: list[dict], net_path: Path, limit: int = 40) -> str:
    """``closure_lanes``' rows as a table, best closures first (:func:`rank`), at most ``limit``
    of them (0: all), with a command for the best."""
    rows = sorted(rows, key=rank)
    width = max([18, *(len(r["admits"]) for r in rows if not r["usable"])])
    lines = [
        f"{'lane':24s} {'length':>8s}  {'admits':{width}s} target lanes (closure-pos range [m])"
    ]
    example = None
    shown = rows if limit <= 0 else rows[:limit]
    for row in rows:
        targets = []
        for side in ("right", "left"):
            n = row.get(side)
            if n is None:
                continue
            if n["usable"]:
                lo, hi = n["closure_pos_m"]
                targets.append(f"{side} {n['lane']} ({lo:g}-{hi:g})")
                if example is None:
                    example = (row["lane"], n["lane"], side, round((lo + hi) / 2))
            else:
                targets.append(f"{side} {n['lane']}: no, {n['why']}")
        if row not in shown:
            continue
        admits_text = "cars" if row["usable"] else row["admits"]
        what = "; ".join(targets) if row["usable"] else "(cannot be closed: not a car lane)"
        mark = "*" if _drawn_otherwise(row) else " "
        lines.append(
            f"{row['lane']:24s} {row['length_m']:7.1f}m{mark} {admits_text:{width}s} {what}"
        )
    if not rows:
        lines.append("(no edge with two lanes passenger cars may use)")
    drawn = [r for r in shown if _drawn_otherwise(r)]
    if drawn:
        lines.append(
            f"* {len(drawn)} lane(s) on edges drawn shorter or longer than their length (e.g. "
            f"{drawn[0]['lane']}: {drawn[0]['length_m']:g} m drawn {drawn[0]['shape_m']:g} m): "
            "positions are SUMO's, along the length; a run maps the road so that its distances "
            "are SUMO's"
        )
    if len(shown) < len(rows):
        lines.append(f"... {len(rows) - len(shown)} more lanes (--limit 0 lists all, --json too)")
    if example:
        lane, target, side, pos = example
        flag = "" if side == "left" else f" --target-lane={target}"
        lines.append(
            f"e.g. cosim run --net {net_path} --closed-lane={lane} --closure-pos {pos}{flag} "
            "--out runs/mine"
        )
    return "\n".join(lines)


def _drawn_otherwise(row: dict) -> bool:
    """Whether a row's edge is drawn longer or shorter than its length (``shape_m``: the mean
    drawn length of the edge's lanes)."""
    return disagrees(row.get("shape_m", row["length_m"]), row["length_m"])


def _read_plain_net(path: Path):
    """The network at ``path``, a ``.net.xml.gz`` decompressed first (as a run reads it)."""
    if not path.name.endswith(".gz"):
        return _read_net(path)
    with tempfile.TemporaryDirectory(prefix="cosim-lanes-") as tmp:
        return _read_net(_inflate(path, Path(tmp) / INFLATED_NET, MAX_NET_BYTES))
