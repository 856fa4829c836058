"""``lanro-collect``: roll out scripted policies in the LANRO environment and write a dataset."""

from __future__ import annotations

import argparse
from pathlib import Path

from lanro.agent.checkpoint import AgentCheckpointError
from lanro.collect.collector import STATE_FILE, collect, partial_dir
from lanro.collect.config import CHECKPOINT_POLICY, CollectConfig
from lanro.commands import (
    LanroArgumentParser,
    UserError,
    int_in,
    non_negative_float,
    positive_int,
    probability,
    refuse_options,
    run_main,
    seed_value,
)
from lanro.datasets.errors import DatasetError
from lanro.datasets.paths import data_root, dataset_output
from lanro.datasets.writer import check_new_dataset
from lanro.env.language import Language
from lanro.env.modes import Mode
from lanro.env.policies import POLICY_NAMES
from lanro.env.reach import MAX_OBJECTS
from lanro.ownership import check_own_place, check_separate
from lanro.progress import progress_bar
from lanro.runtime.cluster import BACKENDS, ClusterError, address_value
from lanro.runtime.run_dir import RunError

PROG = "lanro-collect"
NOISE_POLICIES = ("noisy-expert", "mixed")  # the policies --noise, --epsilon, --wrong-object-prob shape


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
    parser = LanroArgumentParser(
        prog=PROG,
        description="Collect LANRO rollouts into a LeRobot v3.0 dataset (loadable by LeRobotDataset).",
        epilog="example: lanro-collect --mode colorshape --episodes 2000 --policy noisy-expert "
        "--hindsight --seed 0 --out data/cs-noisy",
    )
    parser.add_argument("--mode", choices=[m.value for m in Mode], default="default", help="instruction mode")
    parser.add_argument("--episodes", type=positive_int, default=100, help="number of episodes (default 100)")
    parser.add_argument(
        "--policy",
        choices=[*POLICY_NAMES, CHECKPOINT_POLICY],
        default="noisy-expert",
        help="scripted policy, or 'checkpoint' for a trained one (--checkpoint)",
    )
    parser.add_argument(
        "--noise", type=non_negative_float, default=0.1, help="Gaussian action noise std (noisy-expert)"
    )
    parser.add_argument(
        "--epsilon", type=probability, default=0.05, help="random-action probability per step (noisy-expert)"
    )
    parser.add_argument(
        "--wrong-object-prob",
        type=probability,
        default=0.25,
        help="noisy-expert: episodes aimed at a wrong object",
    )
    parser.add_argument(
        "--hindsight",
        action="store_true",
        help="record the expert hindsight signal (every episode can give one)",
    )
    parser.add_argument(
        "--hindsight-prob",
        type=probability,
        default=None,
        help="fraction of episodes able to give the signal (implies --hindsight; the paper used 0.25)",
    )
    parser.add_argument(
        "--checkpoint",
        help="with --policy checkpoint: a lanro-train run (its latest checkpoint) to collect with",
    )
    parser.add_argument(
        "--num-objects", type=int_in(1, MAX_OBJECTS), default=2, help="objects per episode (default 2)"
    )
    parser.add_argument(
        "--seed", type=seed_value, default=0, help="base seed; episode i gets a seed derived from it"
    )
    parser.add_argument(
        "--workers",
        type=positive_int,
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
        type=address_value,
        help="with --backend ray: the cluster (auto, local, host:port, ray://host:port; default: a "
        "private local instance)",
    )
    parser.add_argument(
        "--out",
        help="dataset to create: a name (under the data root) or a path "
        "(default: a name from the arguments, e.g. colorshape-expert-100ep-seed0)",
    )
    parser.add_argument("--root", help="data root for dataset names (default $LANRO_DATA_ROOT or ./data)")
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
    from lanro.agent.checkpoint import load_agent
    from lanro.runtime.run_dir import resolve_checkpoint

    return load_agent(resolve_checkpoint(path))[1]["fingerprint"]


def check_options(args: argparse.Namespace, given: set[str]) -> None:
    """Refuse options that do not apply to the chosen policy, backend or camera."""
    if args.policy not in NOISE_POLICIES:
        refuse_options(
            given,
            ("noise", "epsilon", "wrong_object_prob"),
            f"to --policy {args.policy} (only noisy-expert, mixed)",
        )
    if args.policy != CHECKPOINT_POLICY:
        refuse_options(given, ("checkpoint",), "without --policy checkpoint")
    if args.backend != "ray":
        refuse_options(given, ("address",), "without --backend ray: --address needs --backend ray")
    if args.camera is None:
        refuse_options(given, ("camera_size",), "without --camera")
    if args.resume and args.overwrite:
        raise UserError("--resume and --overwrite exclude each other: resume keeps the saved shards", 2)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``lanro-collect``."""
    return run_main(
        build_parser(),
        argv,
        _main,
        (DatasetError, ClusterError, AgentCheckpointError, RunError),
        lambda args: what_is_kept(args.out),
    )


def what_is_kept(out: str) -> str:
    """After a stop: whether saved shards can be resumed."""
    work = partial_dir(Path(out))
    if any((work / "shards").glob("*.npz")):
        return f"the shards saved so far are kept: rerun the same command with --resume to finish {out}"
    if (work / STATE_FILE).is_file():  # a resume stopped before its first shard keeps what it resumes
        return f"no episode was saved yet: rerun the same command with --resume to collect {out}"
    return f"nothing was written to {out}: rerun the command"


def output_name(args: argparse.Namespace) -> str:
    """The dataset's name when ``--out`` is not given: its mode, policy, size and seed."""
    return f"{args.mode}-{args.policy}-{args.episodes}ep-seed{args.seed}"


def _main(args: argparse.Namespace, given: set[str]) -> int:
    check_options(args, given)
    args.out = str(dataset_output(args.out or output_name(args), data_root(args.root)))
    check_own_place(Path(args.out))
    if args.checkpoint:
        check_separate(Path(args.out), [Path(args.checkpoint)])
    hindsight_prob = (
        args.hindsight_prob if args.hindsight_prob is not None else (1.0 if args.hindsight else 0.0)
    )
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
    if not args.resume:  # before the progress bar starts (the collection checks again under its lock)
        check_new_dataset(Path(args.out), args.overwrite)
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
    except RuntimeError as error:
        if isinstance(error, ClusterError):
            raise
        raise UserError(f"{error}; {what_is_kept(args.out)}") from None
    finally:
        bar.close()
    print(summary.report(len(Language(Mode.parse(config.mode)).all_sentences())))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
