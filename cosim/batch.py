"""Batches of runs: scenarios x planners x seeds, each run in its own worker process.

libsumo runs one simulation per process, so every run gets a fresh process
(``max_tasks_per_child=1``).  Rows (the run's spec and its ``summary.json`` fields, the nested
configuration left out) are appended to ``results.parquet`` as runs finish, by rewriting the file
atomically.  Run seeds are ``seed + k`` for the k-th run of every scenario and planner, so the
same seeds meet every planner.
"""

from __future__ import annotations

import dataclasses
import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
from tqdm import tqdm

from cosim.config import RunConfig, apply_overrides
from sumo_scenarios import get_scenario


@dataclass(frozen=True)
class RunSpec:
    scenario: str
    planner: str
    seed: int
    overrides: tuple[str, ...] = ()

    def config(self) -> RunConfig:
        cfg = RunConfig(scenario=get_scenario(self.scenario, self.seed))
        cfg = dataclasses.replace(cfg, planner=dataclasses.replace(cfg.planner, name=self.planner))
        return apply_overrides(cfg, list(self.overrides))


def expand(scenarios, planners, runs: int, seed: int, overrides=()) -> list[RunSpec]:
    """Every (scenario, planner, seed) with the same seeds for every planner."""
    return [
        RunSpec(sc, pl, seed + k, tuple(overrides))
        for sc in scenarios
        for pl in planners
        for k in range(runs)
    ]


def run_one(spec: RunSpec) -> dict:
    """Run ``spec`` in this (fresh) process and return its result row."""
    from cosim.planners import make_planner
    from cosim.simulation import Simulation

    row = {"scenario": spec.scenario, "planner": spec.planner, "seed": spec.seed}
    row["overrides"] = ";".join(spec.overrides)
    try:
        cfg = spec.config()
        sim = Simulation(cfg, make_planner(cfg))
        summary = sim.summary(sim.run_captured())
    except Exception as exc:  # the spec itself is bad
        return {**row, "outcome": "error", "detail": f"{type(exc).__name__}: {exc}"}
    summary.pop("config", None)
    for key in ("collided_with", "collisions", "sumo_collisions"):
        summary[key] = str(summary.get(key))
    return {**summary, **row}


def run_batch(specs: list[RunSpec], out: Path, workers: int = 2) -> pd.DataFrame:
    """Run every spec (``workers`` processes) and write ``out / results.parquet``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows: list[dict] = []
    path = out / "results.parquet"
    with ProcessPoolExecutor(max_workers=workers, max_tasks_per_child=1) as pool:
        futures = [pool.submit(run_one, s) for s in specs]
        bar = tqdm(as_completed(futures), total=len(futures), unit="run", dynamic_ncols=True)
        for fut in bar:
            rows.append(fut.result())
            failed = sum(r["outcome"] == "error" for r in rows)
            bar.set_postfix(done=len(rows), failed=failed, remaining=len(specs) - len(rows))
            tmp = path.with_suffix(f".tmp-{os.getpid()}")
            pd.DataFrame(rows).to_parquet(tmp, index=False)
            tmp.replace(path)
    return pd.DataFrame(rows)


def summarize(df: pd.DataFrame) -> pd.DataFrame:
    """Per planner and scenario: runs, success / collision / timeout / error %, mean time."""
    g = df.groupby(["planner", "scenario"], sort=False)
    table = pd.DataFrame(
        {
            "runs": g.size(),
            "success_%": g["outcome"].apply(lambda s: 100 * (s == "success").mean()),
            "collision_%": g["outcome"].apply(lambda s: 100 * (s == "collision").mean()),
            "timeout_%": g["outcome"].apply(lambda s: 100 * (s == "timeout").mean()),
            "error_%": g["outcome"].apply(lambda s: 100 * (s == "error").mean()),
            "time_s": g["completion_time_s"].mean(),
            "merge_s": g["time_to_merge_s"].mean(),
        }
    )
    return table.round(2)
