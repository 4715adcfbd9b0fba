"""``cosim``: run scenarios and list them.

Errors in user input print one line ``cosim: error: ...`` to stderr and exit with status 2,
before anything is written.  ``cosim run`` exits with 0 for the outcomes of the experiment
(success, timeout, collision) and with 1 when the simulator failed at run time (outcome
``error``; the folder is still written, for diagnosis).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import math
import os
import shlex
import sys
from pathlib import Path

from cosim.config import (
    PLANNERS,
    SECTIONS,
    RunConfig,
    config_keys,
    resolve_config,
    toml_values,
)
from cosim.usage import OneLineParser, exit_status, report_usage_error, terminate_as_interrupt
from cosim.versions import versions
from sumo_scenarios import PRESETS, ScenarioError, ScenarioSpec, TrafficSpec
from sumo_scenarios.presets import PRESET_DESCRIPTIONS, scenario_names

EXIT_RUN_FAILED = 1  # cosim run: the simulator failed at run time (outcome "error")


class UserError(Exception):
    """Bad input from the user: reported in one line, exit status 2."""


class _Version(argparse.Action):
    """``--version``: the versions are looked up (git included) only when asked for."""

    def __call__(self, parser, namespace, values, option_string=None):
        v = versions()
        print(f"cosim {v['package']} ({v['git_commit'] or 'no git checkout'}; "
              f"SUMO {v['sumo']}, torch {v['torch']})")  # fmt: skip
        parser.exit()


CONFIG_HELP = "TOML file with [road], [traffic], [planner], [nnmpc], ... tables"


def _closure_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--closed-lane", help="with --net: SUMO lane id to close, e.g. e2_0 (cosim lanes NET)"
    )
    parser.add_argument(
        "--closure-pos", type=float, help="with --net: broken car position [m] along it"
    )
    parser.add_argument(
        "--target-lane", help="with --net: target lane id (default: the lane to the left)"
    )
    parser.add_argument(
        "--routes", type=Path, action="append",
        help="with --net: SUMO routes (vehicles, flows) of your own instead of our traffic "
        "(repeat it for several files)",
    )  # fmt: skip
    parser.add_argument(
        "--additional", type=Path, action="append",
        help="with --net: a SUMO additional file (vTypes, stops, ...) SUMO loads before the "
        "routes (repeat it for several)",
    )  # fmt: skip
    parser.add_argument(
        "--begin", type=float,
        help="with --routes: the SUMO time [s] the run begins at; SUMO runs your demand "
        "scenario.warmup seconds (300) before it",
    )  # fmt: skip


def _build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="cosim", description="Co-simulate an ego planner with SUMO traffic."
    )
    parser.add_argument("--version", action=_Version, nargs=0, help="show the versions and exit")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser)

    run = sub.add_parser("run", help="run one scenario headless and write its outputs")
    src = run.add_mutually_exclusive_group()
    src.add_argument("--scenario", help=f"preset: {', '.join(scenario_names())}")
    src.add_argument("--net", type=Path, help="bring your own SUMO network (.net.xml)")
    _closure_options(run)
    run.add_argument(
        "--planner", default=None,
        help=f"{', '.join(PLANNERS)} or module:factory (default: nnmpc)",
    )  # fmt: skip
    run.add_argument("--seed", type=int, default=None, help="scenario seed (default 0)")
    run.add_argument(
        "--out", type=Path, required=True,
        help="output folder (an earlier run's folder there is replaced; anything else is refused)",
    )  # fmt: skip
    run.add_argument("--config", type=Path, help=CONFIG_HELP)
    run.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
        help=f"override a configuration field; sections: {', '.join(SECTIONS)}",
    )  # fmt: skip
    run.add_argument("--quiet", action="store_true", help="print only the output folder")
    run.add_argument("-v", "--verbose", action="store_true", help="log what the run does")
    run.add_argument("--animate", action="store_true", help="also write run.mp4 (cosim animate)")

    batch = sub.add_parser(
        "batch", help="run scenarios x planners x grid x seeds on worker processes (resumable)"
    )
    batch.add_argument("--scenarios", help="comma-separated presets")
    batch.add_argument(
        "--net", type=Path, help="instead of --scenarios: a SUMO network (.net.xml) of your own"
    )
    _closure_options(batch)
    batch.add_argument(
        "--planners", required=True,
        help=f"comma-separated: {', '.join(PLANNERS)} or module:factory",
    )  # fmt: skip
    batch.add_argument(
        "--runs", type=int, default=20, help="seeds per scenario, planner, grid point (default 20)"
    )
    batch.add_argument("--seed", type=int, default=0, help="first seed (default 0)")
    batch.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    batch.add_argument("--executor", default="process", help="process (default) or dask")
    batch.add_argument("--scheduler", help="with --executor dask: tcp://host:port (default: a "
                       "local cluster of --workers processes)")  # fmt: skip
    batch.add_argument("--run-timeout", type=float, default=None, metavar="SECONDS",
                       help="wall-clock limit per run (default 600 s), else an error")  # fmt: skip
    batch.add_argument("--retry-errors", action="store_true", help="rerun runs that ended in error")
    batch.add_argument("-v", "--verbose", action="store_true", help="log each run as it ends")
    batch.add_argument("--out", type=Path, required=True, help="batch folder (resumed if present)")
    batch.add_argument("--config", type=Path, help=CONFIG_HELP + " for every run")
    batch.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
        help=f"override a configuration field for every run; sections: {', '.join(SECTIONS)}",
    )  # fmt: skip
    batch.add_argument(
        "--grid", action="append", default=[], metavar="KEY=V1,V2,...",
        help="vary a configuration field; several --grid multiply",
    )  # fmt: skip

    report = sub.add_parser("report", help="Table I / Table III and figures of a batch folder")
    report.add_argument("folder", type=Path, help="a cosim batch --out folder")

    figures = sub.add_parser(
        "figures", help="the paper's figures of one run: prediction error, predictions, "
        "planned vs executed, candidates"
    )  # fmt: skip
    figures.add_argument("folder", type=Path, help="a cosim run --out folder")
    figures.add_argument("--out", type=Path, help="folder for the PNGs (default: the run's)")
    figures.add_argument(
        "--at", type=float, metavar="SECONDS",
        help="planning time of the step figures (default: 1 s before the merge)",
    )  # fmt: skip

    lanes = sub.add_parser(
        "lanes", help="the lanes of a SUMO network a closure can use, with their target lanes"
    )
    lanes.add_argument("net", type=Path, help="a SUMO network (.net.xml)")
    lanes.add_argument("--edge", help="only this edge's lanes (an id may begin with '-')")
    lanes.add_argument("--json", action="store_true", help="print one JSON list")
    lanes.add_argument(
        "--limit", type=int, default=40,
        help="list at most this many lanes, the best closures first (default 40; 0: all)",
    )  # fmt: skip

    anim = sub.add_parser("animate", help="an MP4 (or GIF) of a run folder, about real time")
    anim.add_argument("folder", type=Path, help="a cosim run --out folder")
    anim.add_argument(
        "--out", type=Path,
        help="video file, .mp4 or .gif (default: in the run); .png: one frame (see --at)",
    )  # fmt: skip
    anim.add_argument(
        "--at", type=float, metavar="SECONDS",
        help="time of the frame a .png --out shows (default: the middle of the run)",
    )  # fmt: skip

    rep = sub.add_parser("replay", help="replay a run folder in sumo-gui (its fcd.xml)")
    rep.add_argument("folder", type=Path, help="a cosim run --out folder")
    rep.add_argument("--headless", action="store_true", help="run the replay in sumo, no GUI")

    bench = sub.add_parser("bench", help="planner latency, spiral solvers, real-time factor")
    bench.add_argument("--json", action="store_true", help="print one JSON object")
    bench.add_argument("--quick", action="store_true", help="shorter runs, smaller grid")

    scen = sub.add_parser("scenarios", help="list presets and the generator's parameters")
    scen.add_argument("--json", action="store_true")
    return parser


def net_scenario(args: argparse.Namespace) -> dict | None:
    """The ``ScenarioSpec`` fields of ``--net`` and the closure options (None without
    ``--net``), or ``UserError`` naming what is missing."""
    if args.net is None:
        if (args.closed_lane or args.closure_pos is not None or args.target_lane or args.routes
                or args.additional or args.begin is not None):  # fmt: skip
            raise UserError(
                "--closed-lane, --closure-pos, --target-lane, --routes, --additional and --begin "
                "need --net"
            )
        return None
    if not args.closed_lane or args.closure_pos is None:
        raise UserError("--net needs --closed-lane and --closure-pos")
    routes, extra = args.routes or [], args.additional or []
    for flag, path in (("network", args.net), *(("routes", p) for p in routes),
                       *(("additional", p) for p in extra)):  # fmt: skip
        if not path.is_file():
            what = "is not a regular file" if path.exists() else "does not exist"
            raise UserError(f"{flag} file {str(path)!r} {what}")
        if "," in str(path.resolve()):  # SUMO's file options are comma-separated lists
            raise UserError(f"{flag} file {str(path)!r}: SUMO cannot load a name with a comma")
    if args.begin is not None and not routes:
        raise UserError("--begin needs --routes: the generated traffic starts with the run")
    return {
        "name": args.net.name.removesuffix(".gz").removesuffix(".net.xml"),
        "net_file": str(args.net.resolve()),
        "closed_lane_id": args.closed_lane,
        "closure_pos": args.closure_pos,
        "target_lane_id": args.target_lane or "",
        "routes_file": ",".join(str(p.resolve()) for p in routes),
        "additional_files": ",".join(str(p.resolve()) for p in extra),
        **({"begin": args.begin} if args.begin is not None else {}),
    }


def config_from_args(args: argparse.Namespace) -> RunConfig:
    """The resolved run configuration, or ``UserError`` naming what is wrong.

    Precedence, lowest first: the preset (or brought network), ``--config`` file, the flags
    ``--planner`` and ``--seed``, then ``--set``.
    """
    seed = 0 if args.seed is None else args.seed
    if not 0 <= seed < 2**31:
        raise UserError(f"--seed must be in [0, 2^31), got {seed}")
    net = net_scenario(args)
    if net is not None:
        spec = ScenarioSpec(**net, seed=seed)
    else:
        if not args.scenario:
            raise UserError("give --scenario NAME or --net FILE")
        spec = args.scenario
    try:
        return resolve_config(
            spec, planner=args.planner, seed=args.seed, base=args.config,
            assignments=args.overrides,
        )  # fmt: skip
    except KeyError as exc:  # an unknown preset
        raise UserError(exc.args[0]) from None


def _cmd_run(args: argparse.Namespace) -> int:
    from cosim.bridge import SumoRefused
    from cosim.runner import run_to_dir

    config = config_from_args(args)
    try:
        summary = run_to_dir(config, args.out, progress=not args.quiet)
    except KeyError as exc:
        raise UserError(exc.args[0]) from None
    except SumoRefused as exc:  # the input, as SUMO read it
        raise UserError(str(exc)) from None
    if args.animate:
        from cosim.views.animate import animate

        animate(args.out)
    if args.quiet:
        print(args.out)
    else:
        t = summary["completion_time_s"]
        print(
            f"{summary['scenario']} / {summary['planner']} / seed {summary['seed']}: "
            f"{summary['outcome']}"
            + (f" in {t:.2f} s" if t is not None else "")
            + (
                f" (collided with {', '.join(summary['collided_with'])})"
                if summary["collided_with"]
                else ""
            )
        )
        print(f"outputs: {args.out}")
    if summary["outcome"] == "error":  # the simulator failed: not a result of the experiment
        first = (summary.get("detail") or "").splitlines()[:1]
        print(f"cosim: run failed: {''.join(first)} (traceback: {args.out}/summary.json)",
              file=sys.stderr)  # fmt: skip
        return EXIT_RUN_FAILED
    return 0


# Keys a batch sets per run: overriding them would mislabel every row.
RESERVED_KEYS = {
    "planner.name": "use --planners",
    "scenario.seed": "use --seed and --runs",
    "scenario.name": "use --scenarios",
}


def _cmd_batch(args: argparse.Namespace) -> int:
    from cosim.planners import planner_factory
    from cosim.studies.batch import (
        DEFAULT_RUN_TIMEOUT,
        EXECUTORS,
        BatchLocked,
        BatchWriteError,
        SchedulerLost,
        run_batch,
        summarize,
    )
    from cosim.studies.runs import expand, parse_grid

    net = net_scenario(args)
    if net is not None and args.scenarios:
        raise UserError("give --scenarios or --net, not both")
    if net is None and not args.scenarios:
        raise UserError("give --scenarios NAMES or --net FILE")
    scenarios = [net["name"]] if net else [x for x in args.scenarios.split(",") if x]
    planners = [x for x in args.planners.split(",") if x]
    if not scenarios or not planners:
        raise UserError("--scenarios and --planners need at least one name each")
    for name in scenarios if net is None else ():
        if name not in scenario_names():
            raise UserError(f"unknown scenario {name!r}; choose from {', '.join(scenario_names())}")
    for name in planners:
        try:
            planner_factory(name)
        except KeyError as exc:
            raise UserError(exc.args[0]) from None
    if not 1 <= args.runs < 2**31:
        raise UserError(f"--runs must be in [1, 2^31), got {args.runs}")
    if args.workers < 1:
        raise UserError(f"--workers must be >= 1, got {args.workers}")
    if not 0 <= args.seed < 2**31 - args.runs:
        raise UserError(f"--seed must be in [0, 2^31 - runs), got {args.seed}")
    if args.executor not in EXECUTORS:
        raise UserError(f"unknown executor {args.executor!r}; choose from {', '.join(EXECUTORS)}")
    if args.scheduler and args.executor != "dask":
        raise UserError("--scheduler needs --executor dask")
    timeout = DEFAULT_RUN_TIMEOUT if args.run_timeout is None else args.run_timeout
    if not (math.isfinite(timeout) and timeout > 0):
        raise UserError(
            f"--run-timeout must be a finite number of seconds > 0, got {args.run_timeout}"
        )
    grid = parse_grid(args.grid)
    base = toml_values(args.config) if args.config else {}
    keys = [item.partition("=")[0].strip() for item in args.overrides]
    for key in [*keys, *(k for k, _ in grid), *base]:
        if key in RESERVED_KEYS:
            raise UserError(f"{key} is set by the batch itself ({RESERVED_KEYS[key]})")
    specs = expand(scenarios, planners, args.runs, args.seed, args.overrides, grid, base, net)
    check_batch(specs[:: args.runs])
    try:
        df = run_batch(
            specs, args.out, args.workers, args.executor, args.scheduler, timeout,
            args.retry_errors, command=shlex.join(["cosim", *sys.argv[1:]]),
        )  # fmt: skip
    except BatchLocked as exc:
        raise UserError(str(exc)) from None
    except (BatchWriteError, SchedulerLost) as exc:
        print(f"cosim: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as exc:
        print(f"interrupted; rerun the same command to resume from {args.out}", file=sys.stderr)
        return exit_status(exc)
    print(summarize(df).to_string())
    print(f"results: {args.out / 'results.parquet'} (cosim report {args.out} for the tables)")
    return 0


# The sections a planner is built from (``cosim.planners``).
PLANNER_SECTIONS = ("planner", "nnmpc", "vehicle")


def check_batch(specs) -> None:
    """Everything the runs of a batch need, before anything is written: for one seed of every
    scenario x planner x grid point, the configuration resolves, its planner is built (a
    Social-GAN checkpoint loaded; once per distinct planner section) and its scenario's SUMO
    files are generated (once per distinct scenario, and cached for the runs).
    ``UserError`` / ``ValueError`` / ``ScenarioError`` name what is wrong."""
    from cosim.planners import make_planner
    from sumo_scenarios import build

    built: set[str] = set()
    planners: set[str] = set()  # built once per distinct planner, nnmpc and vehicle sections
    for spec in specs:
        config = spec.config()
        sections = config.to_dict()
        planner = json.dumps([sections.get(k) for k in PLANNER_SECTIONS], sort_keys=True)
        if planner not in planners:
            try:
                make_planner(config)
            except KeyError as exc:
                raise UserError(exc.args[0]) from None
            planners.add(planner)
        digest = config.scenario.digest()
        if digest not in built:
            build(config.scenario)
            built.add(digest)


def _cmd_report(args: argparse.Namespace) -> int:
    from cosim.studies.report import write_report

    path = write_report(args.folder)
    print(path.read_text().split("\n## Table III")[0].split("![success]")[0].rstrip())
    print(f"\nreport: {path}")
    return 0


def _cmd_figures(args: argparse.Namespace) -> int:
    from cosim.views.figures import write_figures

    for path in write_figures(args.folder, args.out, args.at):
        print(path)
    return 0


def _cmd_animate(args: argparse.Namespace) -> int:
    from cosim.views.animate import animate

    print(animate(args.folder, args.out, at=args.at))
    return 0


def _cmd_replay(args: argparse.Namespace) -> int:
    from cosim.views.replay import replay

    replay(args.folder, gui=not args.headless)
    return 0


def _cmd_lanes(args: argparse.Namespace) -> int:
    from cosim.usage import json_safe
    from sumo_scenarios.lanes import closure_lanes, format_lanes

    if not args.net.is_file():
        what = "is not a regular file" if args.net.exists() else "does not exist"
        raise UserError(f"network file {str(args.net)!r} {what}")
    rows = closure_lanes(args.net, args.edge)
    text = json.dumps(json_safe(rows), indent=1, allow_nan=False)  # NaN is not JSON: null
    if args.limit < 0:
        raise UserError(f"--limit must be >= 0, got {args.limit}")
    print(text if args.json else format_lanes(rows, args.net, args.limit))
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from cosim.studies.bench import format_bench, run_bench

    res = run_bench(quick=args.quick)
    print(json.dumps(res, indent=1) if args.json else format_bench(res))
    return 0


def _cmd_scenarios(args: argparse.Namespace) -> int:
    keys = config_keys()
    if args.json:
        doc = {
            "presets": PRESET_DESCRIPTIONS,
            "parameters": {key: k.default for key, k in keys.items()},
            "help": {key: {"unit": k.unit, "meaning": k.meaning} for key, k in keys.items()},
        }
        print(json.dumps(doc, indent=1))
        return 0
    print("Presets:")
    for name in scenario_names():
        print(f"  {name:12s} {PRESET_DESCRIPTIONS[name]}")
    print(
        "\nParameters (--set KEY=VALUE, a --config TOML file's [section] tables, --grid), with "
        "their defaults\n(nnmpc.*: the default profile's; planner.profile=paper changes some), "
        "units (- for none) and meanings:"
    )
    for key, k in keys.items():
        print(f"  {key:34s} {k.default!r:14s} {k.unit:8s} {k.meaning}")
    overrides = {
        name: {
            k: v for k, v in dataclasses.asdict(spec.traffic).items()
            if v != dataclasses.asdict(TrafficSpec())[k]
        }
        for name, spec in PRESETS.items()
    }  # fmt: skip
    print("\nPreset traffic settings that differ from the defaults:")
    for name, diff in overrides.items():
        print(f"  {name:12s} " + ", ".join(f"traffic.{k}={v}" for k, v in diff.items()))
    return 0


# Options whose value is a SUMO id, which often begins with "-" (OSM and netedit name the
# reverse direction of edge E "-E"): argparse would take "-E4_2" for an option.
ID_OPTIONS = ("--closed-lane", "--target-lane", "--edge")


def join_id_values(argv: list[str]) -> list[str]:
    """``["--closed-lane", "-E4_2"]`` -> ``["--closed-lane=-E4_2"]``, for ``ID_OPTIONS``."""
    out: list[str] = []
    k = 0
    while k < len(argv):
        a = argv[k]
        if a in ID_OPTIONS and k + 1 < len(argv):
            value = argv[k + 1]
            if value.startswith("-") and not value.startswith("--") and value != "-h":
                out.append(f"{a}={value}")
                k += 2
                continue
        out.append(a)
        k += 1
    return out


def main(argv: list[str] | None = None) -> int:
    argv = join_id_values(sys.argv[1:] if argv is None else list(argv))
    args = _build_parser().parse_args(argv)
    if getattr(args, "verbose", False):
        logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    handlers = {
        "run": _cmd_run,
        "batch": _cmd_batch,
        "report": _cmd_report,
        "figures": _cmd_figures,
        "replay": _cmd_replay,
        "animate": _cmd_animate,
        "bench": _cmd_bench,
        "scenarios": _cmd_scenarios,
        "lanes": _cmd_lanes,
    }
    with terminate_as_interrupt():
        try:
            return handlers[args.command](args)
        except (UserError, ValueError, ScenarioError) as exc:
            return report_usage_error("cosim", exc)
        except BrokenPipeError:  # `cosim scenarios | head`: the reader has what it wanted
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return 0
        except OSError as exc:  # a full disk, a folder that cannot be created
            # a writer that names no file (pyarrow's, on a full disk): name the output folder
            target = exc.filename or getattr(args, "out", None)
            where = f" {str(target)!r}" if target else ""
            return report_usage_error("cosim", f"cannot write{where}: {exc.strerror or exc}")
        except KeyboardInterrupt as exc:  # Ctrl-C or SIGTERM: the outputs were cleaned up
            print("cosim: interrupted; nothing half-written was left", file=sys.stderr)
            return exit_status(exc)


if __name__ == "__main__":
    sys.exit(main())
