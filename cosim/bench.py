"""``cosim bench``: planner latency, spiral solvers, closed-loop real-time factor.

All measurements run in this one process, pinned to one core, one after the other, so that the
ratios inside one run compare like with like on a shared, noisy machine:

- ``planner_step_ms``: median and 99th percentile of the planning-call wall time of each planner
  (and predictor) over a closed-loop run of the same scenario;
- ``spiral``: the CasADi SQP and the scipy L-BFGS-B reference on the same grid of end conditions
  (cold starts from the same initial guess): median solve time, speed-up (scipy / CasADi) and the
  largest end-position error of each;
- ``realtime_factor``: simulated seconds per wall-clock second of the closed loop (NNMPC) and of
  bare SUMO stepping the same scenario (no ego control, no layer).
"""

from __future__ import annotations

import dataclasses
import os
import statistics
import time

import numpy as np

from cosim.config import RunConfig, apply_overrides
from cosim.planners import make_planner
from cosim.simulation import Simulation
from sumo_scenarios import build, get_scenario

BENCH_SCENARIO = "agg-dense"
PLANNERS = (("nnmpc", "sgan"), ("nnmpc", "cv"), ("keep-lane", "-"))


def pin_to_one_core() -> int | None:
    """Restrict this process to one CPU (the lowest it may use); returns it, or None."""
    try:
        cpu = min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpu})
        return cpu
    except (AttributeError, OSError):
        return None


def _config(planner: str, predictor: str, time_limit: float, seed: int) -> RunConfig:
    cfg = RunConfig(scenario=get_scenario(BENCH_SCENARIO, seed))
    sets = [f"planner.name={planner}", f"sim.time_limit={time_limit}"]
    if predictor != "-":
        sets.append(f"planner.predictor={predictor}")
    return apply_overrides(dataclasses.replace(cfg), sets)


def planner_latency(time_limit: float, seed: int = 0) -> tuple[dict, dict]:
    """Per planner: step latency (median, p99) [ms]; and the closed loop's sim and wall time."""
    out, loop = {}, {}
    for planner, predictor in PLANNERS:
        cfg = _config(planner, predictor, time_limit, seed)
        sim = Simulation(cfg, make_planner(cfg))
        t0 = time.perf_counter()
        with sim:
            sim.run()
        wall = time.perf_counter() - t0
        ms = np.array(sim.planner.step_ms)
        out[f"{planner}/{predictor}"] = {
            "median": float(np.median(ms)),
            "p99": float(np.percentile(ms, 99)),
            "calls": int(len(ms)),
        }
        if planner == "nnmpc" and not loop:  # the default predictor
            loop = {"sim_time_s": sim.t, "wall_s": wall, "steps": sim.steps}
    return out, loop


def bare_sumo(steps: int, seed: int = 0) -> float:
    """Simulated seconds per wall second of SUMO alone stepping the bench scenario."""
    import libsumo
    import sumo

    cfg = _config("keep-lane", "-", 80.0, seed)
    files = build(cfg.scenario)
    libsumo.start(
        [
            f"{sumo.SUMO_HOME}/bin/sumo", "-n", str(files.net_file), "-r", str(files.route_file),
            "--step-length", str(cfg.sim.step_length), "--lateral-resolution",
            str(cfg.sim.lateral_resolution), "--no-step-log", "true", "--no-warnings", "true",
            "--time-to-teleport", "-1",
        ]
    )  # fmt: skip
    try:
        t0 = time.perf_counter()
        for _ in range(steps):
            libsumo.simulationStep()
        wall = time.perf_counter() - t0
    finally:
        libsumo.close()
    return steps * cfg.sim.step_length / wall


def spiral_grid(quick: bool) -> list[np.ndarray]:
    lengths = (8.0, 20.0, 40.0) if quick else (8.0, 12.0, 20.0, 30.0, 40.0)
    laterals = (0.0, 1.6, 3.5) if quick else (0.0, 0.8, 1.6, 2.4, 3.2, 3.5)
    headings = (-0.3, 0.0, 0.3)
    return [np.array([length, y, h]) for length in lengths for y in laterals for h in headings]


def spiral_bench(quick: bool, repeats: int = 3) -> dict:
    """CasADi vs scipy L-BFGS-B on the same problems."""
    from nnmpc.spiral import CasadiSpiralSolver, ScipySpiralSolver
    from nnmpc.vehicle import BicycleParams

    k_max = BicycleParams().delta_max
    casadi, scipy = CasadiSpiralSolver(k_max), ScipySpiralSolver(k_max)
    t_c, t_s, e_c, e_s = [], [], [], []
    for end in spiral_grid(quick):
        for solver, times, errs in ((casadi, t_c, e_c), (scipy, t_s, e_s)):
            runs = [solver.solve(end) for _ in range(repeats)]
            times.append(statistics.median(r.solve_ms for r in runs))
            errs.append(runs[0].end_error(end)[0])
    casadi_ms, scipy_ms = statistics.median(t_c), statistics.median(t_s)
    return {
        "casadi_ms": casadi_ms,
        "scipy_ms": scipy_ms,
        "speedup": scipy_ms / casadi_ms,
        "casadi_end_error_m": float(max(e_c)),
        "scipy_end_error_m": float(max(e_s)),
        "problems": len(t_c),
    }


def run_bench(quick: bool = False) -> dict:
    """Every measurement of the module docstring, as the JSON object the README documents."""
    cpu = pin_to_one_core()
    time_limit = 15.0 if quick else 60.0
    latency, loop = planner_latency(time_limit)
    return {
        "planner_step_ms": latency,
        "spiral": spiral_bench(quick),
        "realtime_factor": {
            "closed_loop": loop["sim_time_s"] / loop["wall_s"],
            "bare_sumo": bare_sumo(loop["steps"]),
        },
        "machine": {"cpu": cpu, "scenario": BENCH_SCENARIO, "time_limit_s": time_limit},
    }


def format_bench(res: dict) -> str:
    lines = ["planner step [ms]      median      p99"]
    for key, v in res["planner_step_ms"].items():
        lines.append(f"  {key:18s} {v['median']:9.3f} {v['p99']:9.3f}")
    sp = res["spiral"]
    lines += [
        f"spiral solve [ms]     casadi {sp['casadi_ms']:.3f}   scipy {sp['scipy_ms']:.3f}   "
        f"speed-up {sp['speedup']:.1f}x",
        f"spiral end error [m]  casadi {sp['casadi_end_error_m']:.2e}   "
        f"scipy {sp['scipy_end_error_m']:.2e}   ({sp['problems']} problems)",
        f"real-time factor      closed loop {res['realtime_factor']['closed_loop']:.1f}x   "
        f"bare SUMO {res['realtime_factor']['bare_sumo']:.1f}x",
    ]
    return "\n".join(lines)
