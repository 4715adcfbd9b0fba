"""``cosim bench``: planner latency, spiral solvers, closed-loop real-time factor.

All measurements run in this one process, pinned to one core, one after the other, so that the
ratios inside one run compare like with like on a shared, noisy machine:

- ``planner_step_ms``: median and 99th percentile of the planning-call wall time of each planner
  (and predictor) over a closed-loop run of the same scenario;
- ``spiral``: the CasADi SQP and the scipy L-BFGS-B reference on the same grid of end conditions
  (cold starts from the same initial guess): median solve time, speed-up (scipy / CasADi) and the
  largest end-position error of each;
- ``realtime_factor``: simulated seconds per wall-clock second of the closed loop (NNMPC) and of
  bare SUMO stepping the same scenario (no ego control, no layer);
- ``store``: the cost of storing a finished run in a batch folder that holds 100 runs and one
  that holds 20 000 (:func:`store_bench`);
- ``scaling``: the NNMPC step median against the number of tracked vehicles (3 to 24 within its
  perception radius; it considers the ``max_agents`` = 12 nearest), per predictor, and the
  closed-loop tick against the number of vehicles SUMO simulates (50 to 800, a three-lane road).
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


def _scaling_input(n_agents: int):
    """A planning input: the ego at 3 m/s on a straight two-lane road 30 m behind a broken car,
    ``n_agents`` (up to 25) vehicles at 3 m/s queued in the target lane and in the ego's own,
    all within the planner's 40 m perception radius (3 s of history each)."""
    from nnmpc.geometry import Polyline
    from nnmpc.interface import AgentEstimate, PlannerInput, RoadContext

    s = np.linspace(0.0, 400.0, 81)[:, None]
    src, tgt = Polyline(s * [1.0, 0.0]), Polyline(s * [1.0, 0.0] + [0.0, 3.2])
    road = RoadContext((src, tgt), 0, 1, 3.2, np.array([180.0, 0.0]), 0.0, np.array([200.0, 3.2]))
    k = np.arange(-59, 1)[:, None] * 0.05

    def agent(vid: str, x: float, y: float, v: float) -> AgentEstimate:
        hist = np.column_stack([x + v * k[:, 0], np.full(len(k), y)])
        return AgentEstimate(vid, x, y, 0.0, v, 4.0, 1.8, hist)

    spots = [(150.0 + d, 3.2) for d in np.arange(-37.5, 38.0, 5.0)]  # a target-lane queue
    spots += [(150.0 - d, 0.0) for d in np.arange(8.0, 40.0, 5.0)]  # behind the ego
    spots += [(158.0, 0.0), (166.0, 0.0)]  # between the ego and the broken car
    agents = [agent(f"v{i}", x, y, 3.0) for i, (x, y) in enumerate(spots[:n_agents])]
    agents.append(agent("broken", 180.0, 0.0, 0.0))
    return PlannerInput(0.0, agent("ego", 150.0, 0.0, 3.0), tuple(agents), road, 0.05)


def planner_scaling(counts: tuple[int, ...], calls: int) -> dict:
    """NNMPC step median [ms] against the number of tracked vehicles, per predictor."""
    out = {}
    for predictor in ("sgan", "cv"):
        cfg = _config("nnmpc", predictor, 10.0, 0)
        rows = []
        for n in counts:
            planner = make_planner(cfg)
            inp = _scaling_input(n)
            planner.plan(inp)  # warm-up: first calls build solvers and caches
            for _ in range(calls):
                planner.plan(inp)
            rows.append({"vehicles": n, "median_ms": float(np.median(planner.step_ms[1:]))})
        out[f"nnmpc/{predictor}"] = rows
    return out


def paper_arch_step(calls: int, n_agents: int = 12) -> dict:
    """NNMPC step [ms] with the Social-GAN of the paper's sizes, on the scaling input with
    ``n_agents`` tracked vehicles, and its generator calls per step.  The weights are the
    shipped paper-size checkpoint (``planner.model=paper-size``) when present, else freshly
    initialised (seed 0; the cost does not depend on them): ``weights`` says which."""
    import tempfile
    from pathlib import Path

    import torch

    from nnmpc.sgan import MODELS, Generator, SGANConfig, save_checkpoint

    with tempfile.TemporaryDirectory() as tmp:
        path, weights = MODELS["paper-size"], "trained"
        if not path.is_file():
            torch.manual_seed(0)
            sizes = SGANConfig()  # the defaults are the paper's Table
            path, weights = Path(tmp) / "paper.pt", "random"
            save_checkpoint(path, sizes, Generator(sizes))
        cfg = apply_overrides(_config("nnmpc", "sgan", 10.0, 0), [f"planner.model={path}"])
        planner = make_planner(cfg)
    inp = _scaling_input(n_agents)
    planner.plan(inp)
    calls0 = planner.predictor.calls
    for _ in range(calls):
        planner.plan(inp)
    return {
        "median_ms": float(np.median(planner.step_ms[1:])),
        "generator_calls_per_step": (planner.predictor.calls - calls0) / calls,
        "vehicles": n_agents,
        "weights": weights,
    }


def sim_scaling(sizes: tuple[int, ...], ticks: int) -> list[dict]:
    """Closed-loop tick [ms] (SUMO, sensors and filters, cooperation layer, a keep-lane ego)
    against traffic size: a three-lane road long enough for about ``n`` vehicles."""
    import libsumo

    rows = []
    for n in sizes:
        length = max(300.0, min(5000.0, 5.5 * n))
        cfg = apply_overrides(
            RunConfig(scenario=get_scenario(BENCH_SCENARIO, 0)),
            [f"road.length={length}", "road.lanes=3", "traffic.mean_gap=6",
             "planner.name=keep-lane", "sim.fcd_output=false", f"sim.time_limit={ticks}"],
        )  # fmt: skip
        sim = Simulation(cfg, make_planner(cfg))
        with sim:
            sim.step()
            t0 = time.perf_counter()
            for _ in range(ticks):
                sim.step()
            wall = time.perf_counter() - t0
            vehicles = libsumo.vehicle.getIDCount()
        rows.append({"vehicles": int(vehicles), "step_ms": wall / ticks * 1e3})
    return rows


# The learning world of the env benchmark: true states (no sensors, no filters), no SSM device.
ENV_OVERRIDES = {"sensors.truth": True, "sim.ssm": False}


def env_rate(ticks: int, seed: int = 0) -> dict:
    """The Gymnasium environment (``ENV_OVERRIDES``, its default 0.2 s decisions) under
    uniformly random actions until ``ticks`` SUMO steps are done, episodes' resets included:
    ``env_ticks_per_s`` (ticks per wall second), ``env_realtime_factor`` (simulated seconds per
    wall second), the ticks per second between resets and the episodes run."""
    from cosim.env import LaneChangeEnv

    env = LaneChangeEnv(BENCH_SCENARIO, overrides=ENV_OVERRIDES)
    env.action_space.seed(seed)
    done = episodes = 0
    stepping = 0.0  # [s] wall time inside step(), resets excluded
    t0 = time.perf_counter()
    while done < ticks:
        env.reset(seed=seed + episodes)
        episodes += 1
        sim = env.simulation
        while True:
            t1 = time.perf_counter()
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            stepping += time.perf_counter() - t1
            if terminated or truncated or sim.steps + done >= ticks:
                break
        done += sim.steps
    wall = time.perf_counter() - t0
    env.close()
    dt = env.decision_period / env.ticks
    return {
        "env_ticks_per_s": done / wall,
        "env_realtime_factor": done * dt / wall,
        "env_ticks_per_s_between_resets": done / stepping,
        "episodes": episodes,
        "ticks": done,
    }


STORE_COLUMNS = 54  # measures per result row beside its names (a real row has 58 columns)
PATH_POINTS = 37  # rows of a run's ego path (the median of Table I's runs)


def _store_row(k: int) -> tuple[dict, object]:
    import pandas as pd

    row = {"run_key": f"agg-dense/nnmpc/{k}/0123456789", "scenario": "agg-dense",
           "planner": "nnmpc", "seed": k, "outcome": "success"}  # fmt: skip
    row.update({f"m{j}": 0.001 * (k + j) for j in range(STORE_COLUMNS)})
    t = 0.5 * np.arange(PATH_POINTS)
    return row, pd.DataFrame({"t": t, "s": t - 100.0, "d": np.zeros(PATH_POINTS)})


def store_bench(sizes: tuple[int, ...] = (100, 20_000), adds: int = 200) -> list[dict]:
    """The result store (:class:`cosim.studies.store.ResultStore`) of a folder that already
    holds ``n`` runs (rows of ``STORE_COLUMNS`` measures and ``PATH_POINTS``-point paths),
    for each ``n`` of ``sizes``: ``add_ms`` the median, mean and largest wall time [ms] of
    ``adds`` back-to-back ``add`` calls; ``open_s`` the store's opening (reading what is
    stored) and ``fold_s`` the batch's end (the journal folded into the tables) [s]."""
    import tempfile
    from pathlib import Path

    import pandas as pd

    from cosim.studies.store import PATHS, RESULTS, ResultStore

    out = []
    for n in sizes:
        with tempfile.TemporaryDirectory() as tmp:
            folder = Path(tmp)
            made = [_store_row(k) for k in range(n)]
            pd.DataFrame([r for r, _ in made]).to_parquet(folder / RESULTS, index=False)
            paths = [p.assign(run_key=r["run_key"]) for r, p in made]
            pd.concat(paths, ignore_index=True).to_parquet(folder / PATHS, index=False)
            t0 = time.perf_counter()
            store = ResultStore(folder)
            opened = time.perf_counter() - t0
            new = [_store_row(n + k) for k in range(adds)]
            ms = []
            for row, path in new:
                t1 = time.perf_counter()
                store.add(row, path)
                ms.append(1e3 * (time.perf_counter() - t1))
            t2 = time.perf_counter()
            store.flush()
            folded = time.perf_counter() - t2
        out.append({"rows": n, "add_ms": {"median": statistics.median(ms),
                    "mean": statistics.fmean(ms), "max": max(ms)},
                    "open_s": opened, "fold_s": folded})  # fmt: skip
    return out


def run_bench(quick: bool = False) -> dict:
    """Every measurement of the module docstring, as the JSON object docs/results.md documents."""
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
        "paper_arch_step_ms": paper_arch_step(5 if quick else 20),
        "env_ticks_per_s": (env := env_rate(1000 if quick else 5000))["env_ticks_per_s"],
        "env": env,
        "store": store_bench((100, 2000) if quick else (100, 20_000), 50 if quick else 200),
        "scaling": {
            "planner_step_ms": planner_scaling((3, 6, 12, 24), 10 if quick else 30),
            "sim_step_ms": sim_scaling((50, 200, 800), 40 if quick else 200),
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
        f"learning env          {res['env_ticks_per_s']:.0f} ticks/s "
        f"({res['env']['env_realtime_factor']:.0f}x real time, resets included; "
        f"{res['env']['env_ticks_per_s_between_resets']:.0f} between them; "
        f"{res['env']['episodes']} episodes of random actions)",
    ]
    for s in res["store"]:
        a = s["add_ms"]
        lines.append(
            f"result store at {s['rows']} runs   add [ms] median {a['median']:.2f}, "
            f"mean {a['mean']:.2f}, max {a['max']:.2f}; open {s['open_s']:.2f} s, "
            f"end of batch {s['fold_s']:.2f} s"
        )
    pa = res["paper_arch_step_ms"]
    lines.append(
        f"paper-size Social-GAN step [ms]   {pa['median_ms']:.2f}   "
        f"({pa['generator_calls_per_step']:g} generator calls, {pa['vehicles']} vehicles, "
        f"{pa.get('weights', 'random')} weights)"
    )
    for key, rows in res["scaling"]["planner_step_ms"].items():
        pts = "   ".join(f"{r['vehicles']}: {r['median_ms']:.2f}" for r in rows)
        lines.append(f"{key} step [ms] by tracked vehicles   {pts}")
    pts = "   ".join(f"{r['vehicles']}: {r['step_ms']:.2f}" for r in res["scaling"]["sim_step_ms"])
    lines.append(f"closed-loop tick [ms] by vehicles in SUMO   {pts}")
    return "\n".join(lines)
