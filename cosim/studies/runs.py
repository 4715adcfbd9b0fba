"""The runs of a study: :class:`RunSpec` (one run of a preset, planner, seed and ``--set``
assignments, keyed by its resolved configuration), the grid that expands into them, and
:func:`run_one`, which runs one in this process and gives its result row.
"""

from __future__ import annotations

import functools
import hashlib
import itertools
import json
import os
from dataclasses import dataclass
from typing import Any

import pandas as pd

from cosim.config import RunConfig, parse_assignments, resolve_config
from sumo_scenarios import ScenarioSpec


def input_digests(config: RunConfig) -> dict[str, str]:
    """SHA-1 of every file the run of ``config`` reads besides the code: a brought network,
    routes and additional files, the NNMPC's Social-GAN checkpoint, the PPO policy ("missing"
    for a file that is not there: the run then fails on it)."""
    scen = config.scenario
    files = {"net": scen.net_file}
    for kind, paths in (("routes", scen.route_paths), ("additional", scen.additional_paths)):
        files |= {kind + (f"-{k}" if k else ""): p for k, p in enumerate(paths)}
    planner = config.planner
    if planner.name == "nnmpc" and planner.predictor == "sgan":
        from cosim.config import predictor_model
        from nnmpc.sgan import model_path

        files["model"] = str(model_path(predictor_model(config)))
    elif planner.name == "ppo":
        from cosim.rl import POLICY

        files["policy"] = str(POLICY if planner.model == "default" else planner.model)
    return {name: _file_digest(path) for name, path in files.items() if path}


def _file_digest(path: str) -> str:
    try:
        st = os.stat(path)
    except OSError:
        return "missing"
    return _digest(os.path.abspath(path), st.st_mtime_ns, st.st_size)


@functools.lru_cache(maxsize=256)
def _digest(path: str, mtime_ns: int, size: int) -> str:
    """The file's SHA-1, computed once per (path, modification time, size)."""
    h = hashlib.sha1()
    try:
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
    except OSError:
        return "unreadable"
    return h.hexdigest()


@dataclass(frozen=True)
class RunSpec:
    """One run: a preset, a planner, a scenario seed, ``--set`` assignments and the values of
    the batch's ``--config`` file (``((key, value), ...)``, below planner and seed)."""

    scenario: str
    planner: str
    seed: int
    overrides: tuple[str, ...] = ()
    base: tuple[tuple[str, Any], ...] = ()
    # a brought network: the ScenarioSpec fields (name, net_file, closed_lane_id, ...) of
    # ``cosim batch --net``, ``scenario`` its name; empty: ``scenario`` is a preset
    net: tuple[tuple[str, Any], ...] = ()

    def config(self) -> RunConfig:
        scenario = ScenarioSpec(**dict(self.net), seed=self.seed) if self.net else self.scenario
        return resolve_config(
            scenario, planner=self.planner, seed=self.seed, base=dict(self.base),
            assignments=self.overrides,
        )  # fmt: skip

    @functools.cached_property
    def key(self) -> str:
        """``scenario/planner/seed/digest``: equal for specs whose configurations and input
        files' contents (:func:`input_digests`) are equal: a run whose routes file, network,
        policy or checkpoint was edited since is a new run, not a resumed one.

        Cached: resolving the configuration is the costly part, and a batch asks often."""
        cfg = self.config()
        text = json.dumps(
            {"config": cfg.key_dict(), "files": input_digests(cfg)}, sort_keys=True, default=str
        )
        digest = hashlib.sha1(text.encode()).hexdigest()[:10]
        return f"{self.scenario}/{self.planner}/{self.seed}/{digest}"

    def columns(self) -> dict:
        """The spec's columns in a result row: names, seed, the overrides and the noise scales.

        Each ``--set`` / ``--grid`` key also gets a column of its own (``traffic.mean_gap``...),
        so a report can group by it.
        """
        row = {
            "run_key": self.key,
            "scenario": self.scenario,
            "planner": self.planner,
            "seed": self.seed,
            "overrides": ";".join(self.overrides),
        }
        sensors = self.config().sensors
        row["localization_scale"] = sensors.localization_scale
        row["perception_scale"] = sensors.perception_scale
        for key, value in self.net:  # a brought network: where the closure is
            if key != "name":
                row[f"scenario.{key}"] = value
        for key, value in self.base:
            row[key] = ",".join(map(str, value)) if isinstance(value, tuple) else str(value)
        row.update(parse_assignments(self.overrides))
        return row


def parse_grid(items: list[str]) -> list[tuple[str, list[str]]]:
    """``["sensors.localization_scale=1,2,5"]`` -> ``[("sensors.localization_scale", [...])]``."""
    grid = []
    for item in items:
        key, sep, values = item.partition("=")
        vals = [v.strip() for v in values.split(",") if v.strip()]
        if not sep or not key.strip() or not vals:
            raise ValueError(f"--grid expects key=v1,v2,..., got {item!r}")
        if key.strip() in [k for k, _ in grid]:
            raise ValueError(f"--grid key {key.strip()!r} given twice")
        grid.append((key.strip(), vals))
    return grid


def expand(
    scenarios: list[str],
    planners: list[str],
    runs: int,
    seed: int,
    overrides: list[str] | tuple[str, ...] = (),
    grid: list[tuple[str, list[str]]] = (),
    base: dict[str, Any] | None = None,
    net: dict[str, Any] | None = None,
) -> list[RunSpec]:
    """Every scenario x planner x grid point x run; run k has seed ``seed + k`` everywhere.

    ``grid`` values multiply (two keys of three values each make nine points); a grid value
    is applied after ``overrides``; ``base`` (a ``--config`` file's values) before both.
    ``net``: the ``ScenarioSpec`` fields of a brought network (``scenarios`` its name).
    """
    points = list(itertools.product(*[[f"{k}={v}" for v in vals] for k, vals in grid]))
    pairs = tuple((base or {}).items())
    net_pairs = tuple((net or {}).items())
    return [
        RunSpec(sc, pl, seed + k, (*overrides, *point), pairs, net_pairs)
        for sc in scenarios
        for pl in planners
        for point in points
        for k in range(runs)
    ]


def _flat(summary: dict) -> dict:
    summary = dict(summary)
    summary.pop("config", None)
    for key in ("collided_with", "collisions", "sumo_collisions"):
        summary[key] = str(summary.get(key))
    return summary


def error_row(spec: RunSpec, reason: str) -> dict:
    """The row of a run that produced no summary: outcome ``error`` and ``reason``."""
    try:
        cols = spec.columns()
    except Exception:  # noqa: BLE001 - a spec that cannot even be resolved
        cols = {"scenario": spec.scenario, "planner": spec.planner, "seed": spec.seed}
        cols["run_key"] = f"{spec.scenario}/{spec.planner}/{spec.seed}/unresolved"
    return {**cols, "outcome": "error", "detail": reason}


def run_one(spec: RunSpec) -> tuple[dict, pd.DataFrame | None]:
    """Run ``spec`` in this process: its result row and the ego's road-frame path."""
    from cosim.planners import make_planner
    from cosim.simulation import Simulation

    try:
        cfg = spec.config()
        sim = Simulation(cfg, make_planner(cfg))
        summary = sim.summary(sim.run_captured())
    except Exception as exc:  # the spec itself is bad, or SUMO refused the scenario
        return error_row(spec, f"{type(exc).__name__}: {exc}"), None
    path = sim.recorder.ego_path(sim.context) if sim.context is not None else None
    return {**_flat(summary), **spec.columns()}, path
