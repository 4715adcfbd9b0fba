"""The Python API: one run of a scenario, as ``cosim run`` does it, returned as data.

Example::

    import cosim

    res = cosim.run("agg-dense", planner="nnmpc", seed=3,
                    overrides={"planner.predictor": "cv", "sim.time_limit": 40})
    res.outcome                    # "success", "timeout", "collision" or "error"
    res.summary["time_to_merge_s"] # every summary.json key
    res.trajectories               # one row per vehicle per 0.05 s step (pandas)
    res.ego                        # one row per tracker tick: commands, estimates, diagnostics
    res.plans                      # what the planner weighed at every planning step
    res.candidates                 # each candidate's cost and rejection, every planning step
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from cosim.config import RunConfig, apply_values
from cosim.config import resolve_config as _resolve
from sumo_scenarios import ScenarioSpec


@dataclass(frozen=True)
class RunResult:
    """A finished run: ``summary`` (the ``summary.json`` dict), its ``outcome``, and the
    ``trajectories``, ``ego``, ``plans`` and ``candidates`` tables (``docs/outputs.md``);
    ``folder``: where they were written, or None."""

    summary: dict
    trajectories: pd.DataFrame
    ego: pd.DataFrame
    plans: pd.DataFrame
    candidates: pd.DataFrame  # one row per planning time and candidate: cost, reject, chosen
    folder: Path | None = None

    @property
    def outcome(self) -> str:
        return self.summary["outcome"]


def resolve_config(
    scenario: str | ScenarioSpec,
    planner: str = "nnmpc",
    seed: int = 0,
    overrides: Mapping[str, Any] | Sequence[str] | None = None,
    config: RunConfig | str | Path | None = None,
) -> RunConfig:
    """The run's configuration, lowest precedence first: the preset (or ``ScenarioSpec``), then
    ``config`` (a :class:`RunConfig`, or a TOML file as ``cosim run --config`` reads), then
    ``planner`` and ``seed``, then ``overrides`` (``{"section.field": value}`` or
    ``["section.field=value", ...]``).  ``ValueError`` / ``KeyError`` name a bad value,
    ``TypeError`` an argument of the wrong type."""
    _check_types(scenario, planner, seed, overrides, config)
    if overrides is None or isinstance(overrides, Mapping):
        values, assignments = overrides, ()
    else:
        values, assignments = None, list(overrides)
    return _resolve(
        scenario, planner=planner, seed=seed, base=config, values=values, assignments=assignments
    )


def _check_types(scenario, planner, seed, overrides, config, out=None) -> None:
    """``TypeError`` naming the first argument of a type the API does not take."""

    def bad(name: str, value: object, expected: str) -> TypeError:
        return TypeError(f"{name} must be {expected}, got {type(value).__name__} {value!r}")

    if not isinstance(scenario, (str, ScenarioSpec)):
        raise bad("scenario", scenario, "a preset name or a ScenarioSpec")
    if not isinstance(planner, str):
        raise bad("planner", planner, "a planner name (str)")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise bad("seed", seed, "an int")
    if overrides is not None and (
        isinstance(overrides, (str, bytes)) or not isinstance(overrides, (Mapping, Sequence))
    ):
        raise bad("overrides", overrides, 'a mapping or a list of "key=value" strings')
    if config is not None and not isinstance(config, (RunConfig, str, Path)):
        raise bad("config", config, "a RunConfig or a TOML file path")
    if out is not None and not isinstance(out, (str, Path)):
        raise bad("out", out, "a folder path (str or Path)")


def run(
    scenario: str | ScenarioSpec,
    *,
    planner: str = "nnmpc",
    seed: int = 0,
    overrides: Mapping[str, Any] | Sequence[str] | None = None,
    config: RunConfig | str | Path | None = None,
    out: str | Path | None = None,
) -> RunResult:
    """Run one scenario (a preset name or a :class:`ScenarioSpec`) with ``planner``.

    Files are written only when ``out`` is given: then the folder ``cosim run --out`` writes
    (replaced if it holds an earlier run).  A failure inside the simulation is outcome
    ``error`` with the reason in ``summary["detail"]``, as on the command line; bad input raises
    ``ValueError`` (or ``KeyError`` for an unknown planner) before anything runs, and so does
    SUMO's refusal to start the run (``cosim.bridge.SumoRefused``, SUMO's reason in one line).
    """
    from cosim.runner import prepare, raise_if_refused, run_to_dir
    from cosim.usage import json_safe

    _check_types(scenario, planner, seed, overrides, config, out)
    cfg = resolve_config(scenario, planner, seed, overrides, config)
    if out is not None:
        folder = Path(out)
        run_to_dir(cfg, folder)
        return RunResult(
            json.loads((folder / "summary.json").read_text()),
            pd.read_parquet(folder / "trajectories.parquet"),
            pd.read_parquet(folder / "ego.parquet"),
            pd.read_parquet(folder / "plans.parquet"),
            pd.read_parquet(folder / "candidates.parquet"),
            folder.resolve(),
        )
    cfg = apply_values(cfg, {"sim.fcd_output": False})
    sim = prepare(cfg)
    wall = sim.run_captured()
    raise_if_refused(sim)
    summary = json_safe(sim.summary(wall))  # as summary.json has it
    rec = sim.recorder
    return RunResult(
        summary, rec.trajectories(), rec.ego_log(), rec.plans_log(), rec.candidates_log()
    )
