"""``lanro-collect``: roll out scripted policies in the LANRO environment and write a dataset."""

from __future__ import annotations

import argparse
import sys

from lanro.cluster import BACKENDS, ClusterError
from lanro.collect.collector import collect
from lanro.collect.config import CHECKPOINT_POLICY, CollectConfig
from lanro.datasets.errors import DatasetError
from lanro.env.language import Language
from lanro.env.modes import Mode
from lanro.env.policies import POLICY_NAMES
from lanro.progress import progress_bar


def parse_size(text: str) -> tuple[int, int]:
    """Parse ``HxW`` (e.g. ``96x96``) into (height, width)."""
    try:
        height, width = (int(part) for part in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not HEIGHTxWIDTH, e.g. 96x96") from None
    if not (8 <= height <= 1024 and 8 <= width <= 1024):
        raise argparse.ArgumentTypeError(f"{text!r}: height and width must lie in 8..1024")
    return height, width


def build_parser() -> argparse.ArgumentParser:
    """The command-line interface."""
    parser = argparse.ArgumentParser(
        prog="lanro-collect",
        description="Collect LANRO rollouts into a LeRobot v3.0 dataset (loadable by LeRobotDataset).",
        epilog="example: lanro-collect --mode colorshape --episodes 2000 --policy noisy-expert "
        "--hindsight --seed 0 --out data/cs-noisy",
    )
    parser.add_argument("--mode", choices=[m.value for m in Mode], default="default", help="instruction mode")
    parser.add_argument("--episodes", type=int, default=100, help="number of episodes (default 100)")
    parser.add_argument(
        "--policy",
        choices=[*POLICY_NAMES, CHECKPOINT_POLICY],
        default="noisy-expert",
        help="scripted policy, or 'checkpoint' for a trained one (--checkpoint)",
    )
    parser.add_argument("--noise", type=float, default=0.1, help="Gaussian action noise std (noisy-expert)")
    parser.add_argument("--epsilon", type=float, default=0.05, help="random-action probability per step")
    parser.add_argument(
        "--wrong-object-prob", type=float, default=0.25, help="noisy-expert: episodes aimed at a wrong object"
    )
    parser.add_argument(
        "--hindsight",
        action="store_true",
        help="record the expert hindsight signal (every episode can give one)",
    )
    parser.add_argument(
        "--hindsight-prob",
        type=float,
        default=None,
        help="fraction of episodes able to give the signal (implies --hindsight; the paper used 0.25)",
    )
    parser.add_argument(
        "--checkpoint",
        help="with --policy checkpoint: a lanro-train run (its latest checkpoint) to collect with",
    )
    parser.add_argument("--num-objects", type=int, default=2, help="objects per episode (default 2)")
    parser.add_argument(
        "--seed", type=int, default=0, help="base seed; episode i gets a seed derived from it"
    )
    parser.add_argument(
        "--workers",
        type=int,
        default=None,
        help="workers, each with its own env (default: 1 local; one per cluster CPU with Ray)",
    )
    parser.add_argument(
        "--backend",
        choices=BACKENDS,
        default="local",
        help="local processes, or Ray actors on a cluster (pip install 'lanro[ray]')",
    )
    parser.add_argument(
        "--address",
        default=None,
        help="with --backend ray: the cluster (auto, ray://host:port; default: a private local instance)",
    )
    parser.add_argument("--out", required=True, help="dataset directory to create")
    parser.add_argument(
        "--camera",
        nargs="?",
        const="front",
        default=None,
        metavar="NAME",
        help="also store rendered frames as observation.images.NAME (default name: front)",
    )
    parser.add_argument("--camera-size", type=parse_size, default=(96, 96), metavar="HxW", help="frame size")
    parser.add_argument(
        "--resume", action="store_true", help="finish an interrupted collection with the same args"
    )
    parser.add_argument("--overwrite", action="store_true", help="replace an existing dataset at --out")
    return parser


def checkpoint_fingerprint(path: str) -> str:
    """The policy fingerprint of a run or checkpoint (it enters the dataset's content)."""
    from lanro.eval.policy_eval import resolve_checkpoint
    from lanro.train.checkpoint import load_agent

    return load_agent(resolve_checkpoint(path))[1]["fingerprint"]


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``lanro-collect``."""
    args = build_parser().parse_args(argv)
    hindsight_prob = (
        args.hindsight_prob if args.hindsight_prob is not None else (1.0 if args.hindsight else 0.0)
    )
    try:
        config = CollectConfig(
            mode=args.mode,
            episodes=args.episodes,
            policy=args.policy,
            seed=args.seed,
            noise_std=args.noise,
            epsilon=args.epsilon,
            wrong_object_prob=args.wrong_object_prob,
            hindsight_prob=hindsight_prob,
            num_objects=args.num_objects,
            camera=args.camera,
            camera_height=args.camera_size[0],
            camera_width=args.camera_size[1],
            checkpoint=args.checkpoint,
            checkpoint_fingerprint=checkpoint_fingerprint(args.checkpoint) if args.checkpoint else None,
        )
        if args.workers is not None and args.workers < 1:
            raise ValueError(f"--workers {args.workers}: use at least 1")
        if args.address and args.backend != "ray":
            raise ValueError("--address needs --backend ray")
    except ValueError as error:
        print(f"lanro-collect: error: {error}", file=sys.stderr)
        return 2
    counts = {"episodes": 0, "successes": 0}
    bar = progress_bar(config.episodes, "ep", f"collect {config.mode}")

    def progress(success: bool, signal: bool) -> None:
        counts["episodes"] += 1
        counts["successes"] += success
        bar.update(1)
        bar.set_postfix(success=f"{counts['successes'] / counts['episodes']:.0%}", refresh=False)

    try:
        summary = collect(
            config,
            args.out,
            workers=args.workers,
            resume=args.resume,
            overwrite=args.overwrite,
            progress=progress,
            backend=args.backend,
            address=args.address,
        )
    except (DatasetError, ClusterError) as error:
        bar.close()
        print(f"lanro-collect: error: {error}", file=sys.stderr)
        return 1
    except RuntimeError as error:
        bar.close()
        print(
            f"lanro-collect: error: {error}; the shards saved so far are kept: "
            f"rerun the same command with --resume to finish {args.out}",
            file=sys.stderr,
        )
        return 1
    except KeyboardInterrupt:
        bar.close()
        print(
            f"lanro-collect: interrupted; rerun the same command with --resume to finish {args.out}",
            file=sys.stderr,
        )
        return 130
    bar.close()
    print(summary.report(len(Language(Mode.parse(config.mode)).all_sentences())))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
