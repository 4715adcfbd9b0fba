"""``training``: build Social-GAN datasets from SUMO, train, evaluate.

Errors in user input print one line ``training: error: ...`` to stderr and exit with status 2,
and leave nothing half-written.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

from cosim.usage import OneLineParser, json_safe, report_usage_error


def _build_parser() -> argparse.ArgumentParser:
    from training.train import ARCHITECTURES

    parser = OneLineParser(
        prog="training", description="Social-GAN datasets, training, evaluation."
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser)

    ds = sub.add_parser("dataset", help="SUMO-only runs of the training family -> train/val/test")
    ds.add_argument(
        "--out", type=Path, required=True,
        help="dataset folder (an earlier dataset there is replaced; anything else is refused)",
    )  # fmt: skip
    ds.add_argument("--scenes", type=int, default=400, help="number of scenes (default 400)")
    ds.add_argument("--seed", type=int, default=1, help="seed of the scene seeds (default 1)")
    ds.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    ds.add_argument("--time-limit", type=float, default=60.0, help="[s] per scene (default 60)")
    ds.add_argument(
        "--noise-std", type=float, default=0.1,
        help="[m] position noise per axis of each fix (default 0.1, the perception's)",
    )  # fmt: skip
    ds.add_argument(
        "--raw-positions", action="store_true",
        help="the true centres plus independent noise per 0.3 s frame, instead of the "
        "perception's filtered tracks (what the planner reads; the default)",
    )  # fmt: skip

    tr = sub.add_parser("train", help="train the Social-GAN; rerun on the same --out to resume")
    tr.add_argument("--data", type=Path, required=True, help="dataset folder")
    tr.add_argument("--out", type=Path, required=True, help="checkpoint folder")
    tr.add_argument("--epochs", type=int, default=20, help="epochs in total (default 20)")
    tr.add_argument(
        "--patience", type=int, default=0,
        help="stop after this many epochs without a better validation figure (default 0: "
        "train all --epochs)",
    )  # fmt: skip
    tr.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    tr.add_argument(
        "--arch", choices=sorted(ARCHITECTURES), default="paper",
        help="layer sizes: paper (the default: the paper's Table, 906 k generator parameters) "
        "or compact (narrower; the planner's shipped default model, make sgan-model)",
    )  # fmt: skip
    tr.add_argument(
        "--rollout-steps", type=int, default=0,
        help="train on planner-style rollouts of this many steps (own predictions fed back; "
        "default 0: one call of t_pred steps)",
    )  # fmt: skip
    tr.add_argument(
        "--best-of-k", type=int, default=None,
        help="samples of the variety loss (default: the config's, 20)",
    )  # fmt: skip
    tr.add_argument("--device", default="cpu", help="torch device: cpu (default) or cuda")

    ev = sub.add_parser("eval", help="ADE / FDE on a split, against constant velocity (JSON)")
    ev.add_argument(
        "--model",
        required=True,
        help="checkpoint, or a shipped one by name: default (= compact), paper-size",
    )
    ev.add_argument("--data", type=Path, required=True, help="split folder, e.g. data/sgan/test")
    ev.add_argument("--seed", type=int, default=0, help="seed of the noise samples (default 0)")

    pp = sub.add_parser("ppo", help="train the PPO baseline (cosim --planner ppo) in the env")
    pp.add_argument("--out", type=Path, required=True, help="folder: policy.zip, curve.csv/png")
    pp.add_argument("--steps", type=int, default=200_000, help="decisions in all (default 2e5)")
    pp.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    pp.add_argument("--envs", type=int, default=2, help="environments, a process each (default 2)")
    pp.add_argument(
        "--demos", type=int, default=0, help="gap-rule episodes to clone first (default 0: none)"
    )
    return parser


def _cmd_dataset(args: argparse.Namespace) -> int:
    from training.dataset import DatasetConfig, build_dataset

    if args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    cfg = DatasetConfig(
        scenes=args.scenes, seed=args.seed, time_limit=args.time_limit,
        noise_std=args.noise_std, tracked=not args.raw_positions,
    )  # fmt: skip
    meta = build_dataset(cfg, args.out, workers=args.workers)
    for split, c in meta["counts"].items():
        print(
            f"{split}: {c['scenes']} scenes, {c['sequences']} sequences "
            f"({c['interactive']} interactive), {c['agents']} agents"
        )
    print(f"data points (sequences): {meta['data_points']}  (the paper had 27,550)")
    for seed, why in meta["failed_scenes"].items():
        print(f"scene {seed} failed and was left out: {why}")
    print(f"dataset: {Path(args.out).resolve()}")
    return 0


def _cmd_train(args: argparse.Namespace) -> int:
    from nnmpc.sgan import SGANConfig, resolve_device
    from training.train import ARCHITECTURES, train

    device = resolve_device(args.device)
    cfg = dataclasses.replace(
        SGANConfig(), **ARCHITECTURES[args.arch], rollout_steps=args.rollout_steps
    )
    if args.best_of_k is not None:
        cfg = dataclasses.replace(cfg, best_of_k=args.best_of_k)
    result = train(
        args.data, args.out, cfg, args.epochs, seed=args.seed, device=device,
        patience=args.patience,
    )  # fmt: skip
    stopped = " (stopped early: no better for --patience epochs)" if result["stopped_early"] else ""
    print(
        f"best validation ADE {result['best_val_ade']:.3f} m ({result['best_measure']}, z = 0: "
        f"best.pt's) after {len(result['epochs'])} epochs{stopped}; checkpoints in {args.out}"
    )
    return 0


def _cmd_eval(args: argparse.Namespace) -> int:
    from training.evaluate import evaluate

    figures = json_safe(evaluate(args.model, args.data, seed=args.seed))  # NaN: null
    print(json.dumps(figures, indent=1, allow_nan=False))
    return 0


def _cmd_ppo(args: argparse.Namespace) -> int:
    if args.steps < 1 or args.envs < 1:
        raise ValueError(f"--steps and --envs must be >= 1, got {args.steps} and {args.envs}")
    if args.demos < 0:
        raise ValueError(f"--demos must be >= 0, got {args.demos}")
    try:
        import stable_baselines3  # noqa: F401

        from training.ppo import train
    except ImportError:
        raise ValueError("training ppo needs stable-baselines3: pip install -e '.[rl]'") from None
    result = train(args.out, args.steps, args.seed, args.envs, args.demos)
    print(json.dumps(result, indent=1))
    return 0


def main(argv: list[str] | None = None) -> int:
    args = _build_parser().parse_args(argv)
    handlers = {"dataset": _cmd_dataset, "train": _cmd_train, "eval": _cmd_eval, "ppo": _cmd_ppo}
    try:
        return handlers[args.command](args)
    except ValueError as exc:  # DatasetError, CheckpointError and bad values
        return report_usage_error("training", exc)


if __name__ == "__main__":
    sys.exit(main())
