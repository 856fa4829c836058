"""``lanro-eval``: measure trained models.

``--policy RUN --mode M --episodes N`` evaluates an LCSAC policy in the environment; ``--hipss MODEL
--dataset DATA`` reports a HIPSS model's free-running accuracy and its colour and shape confusion."""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from pathlib import Path

from lanro import locking
from lanro.agent.checkpoint import AgentCheckpointError, load_agent
from lanro.atomic import clean_leftovers, write_directory, write_file
from lanro.commands import (
    LanroArgumentParser,
    UserError,
    int_at_least,
    int_in,
    positive_int,
    refuse_options,
    run_main,
    seed_value,
)
from lanro.datasets.errors import DatasetError
from lanro.datasets.paths import data_root, resolve
from lanro.datasets.reader import LanroDataset
from lanro.devices import add_device_argument
from lanro.env.modes import Mode
from lanro.env.reach import MAX_OBJECTS
from lanro.eval.compare import group, load_curve, markdown_table, plot
from lanro.eval.hipss_eval import evaluate_hipss
from lanro.eval.policy_eval import evaluate_policy, resolve_checkpoint
from lanro.hipss.checkpoint import CheckpointError, load_checkpoint
from lanro.hipss.metrics import format_metrics
from lanro.ownership import check_own_place, check_replaceable, check_separate
from lanro.runtime.cluster import BACKENDS, ClusterError, address_value
from lanro.runtime.run_dir import RunError
from lanro.threads import torch_threads

PROG = "lanro-eval"
SUMMARY_FILE, VIDEOS_DIR = "summary.json", "videos"


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``lanro-eval``."""
    parser = LanroArgumentParser(
        prog=PROG,
        description="Evaluate a trained LCSAC policy in the environment, or a HIPSS model on a dataset.",
        epilog="examples:\n"
        "  lanro-eval --policy runs/cs-hipss-1 --mode colorshape --episodes 200\n"
        "  lanro-eval --hipss runs/hipss-cs-noisy --dataset data/cs-other --out evals/hipss-cs\n"
        "  lanro-eval --compare runs/cs-lcsac-* runs/cs-heir-* runs/cs-hipss-* --plot curves.png",
    )
    what = parser.add_mutually_exclusive_group(required=True)
    what.add_argument("--policy", help="a run directory (its latest checkpoint) or a checkpoint directory")
    what.add_argument("--hipss", help="HIPSS model directory (saved by lanro-relabel)")
    what.add_argument(
        "--compare", nargs="+", metavar="RUN", help="learning curves of runs, grouped by method"
    )
    parser.add_argument("--plot", help="with --compare: write the curves to this PNG")
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace an existing --plot file, or an earlier evaluation in --out (its summary.json and "
        "videos; never a folder that holds other files)",
    )
    parser.add_argument("--dataset", help="with --hipss: dataset (path or name under --root)")
    parser.add_argument(
        "--mode",
        choices=[m.value for m in Mode],
        help="with --policy: instruction mode (default: the one it was trained in)",
    )
    parser.add_argument(
        "--episodes", type=positive_int, default=200, help="with --policy: evaluation episodes"
    )
    parser.add_argument("--num-objects", type=int_in(1, MAX_OBJECTS), default=2)
    parser.add_argument(
        "--seed", type=seed_value, default=0, help="evaluation seed set (disjoint from training)"
    )
    parser.add_argument(
        "--video",
        type=int_at_least(0),
        default=0,
        metavar="N",
        help="with --policy: render N episodes to MP4",
    )
    parser.add_argument("--root", help="data root for dataset names (default $LANRO_DATA_ROOT or ./data)")
    parser.add_argument(
        "--out",
        help="a new directory for the evaluation: summary.json and, with --video, videos/ (default with "
        "--video: evals/<policy>[-<mode>]-seed<seed>, a folder per policy and seed set)",
    )
    parser.add_argument("--json", action="store_true", help="print the JSON report instead of the table")
    parser.add_argument("--threads", type=positive_int, default=1, help="torch threads (default 1)")
    add_device_argument(parser, "the policy or the HIPSS model (episodes step on the CPU)")
    parser.add_argument(
        "--backend",
        choices=BACKENDS,
        default="local",
        help="with --policy: episodes in this process, or on Ray actors (pip install 'lanro[ray]')",
    )
    parser.add_argument(
        "--address",
        type=address_value,
        help="with --backend ray: the cluster (auto, local, host:port, ray://host:port; default: local "
        "instance)",
    )
    parser.add_argument(
        "--workers",
        type=positive_int,
        help="with --policy: processes rolling the episodes out, at most one per episode (local default: "
        "1, this process; ray default: one actor per cluster CPU); the report is the same for any count",
    )
    return parser


def print_table(report: dict) -> None:
    """The readable summary."""
    print(
        f"HIPSS {report['model']} [{report['model_fingerprint']}] on {report['dataset']} ({report['mode']})"
    )
    if report["trained_on_this_dataset"]:
        print("  note: the model was trained on this dataset; only its held-out fifth is unseen")
    for key, title in (("successes", "successful episodes"), ("contacts", "wrong-object contacts vs expert")):
        part = report[key]
        print(f"  {title:<34} {format_metrics(part['metrics'])}")
    colours = report["contacts"].get("confusion", {}).get("colour") or report["successes"].get(
        "confusion", {}
    ).get("colour", {})
    mistakes = [
        f"{true}->{predicted} x{count}"
        for true, row in colours.items()
        for predicted, count in row.items()
        if predicted != true
    ]
    print(f"  colour confusions: {', '.join(mistakes) if mistakes else 'none'}")


def print_policy_table(report: dict) -> None:
    """The readable policy summary."""
    low, high = report["success_ci95"]
    print(
        f"policy {report['checkpoint']} [{report['fingerprint']}] in {report['mode']} "
        f"(trained in {report['trained_mode']}), {report['episodes']} episodes"
    )
    print(f"  success at the last step  {report['success_rate']:.3f}  (95 % CI {low:.3f}-{high:.3f})")
    print(f"  mean return               {report['mean_return']:.2f}")
    print(f"  wrong-object contact      {report['wrong_contact_rate']:.3f} of episodes")
    for key, title in (("per_colour", "colour"), ("per_shape", "shape"), ("per_instruction", "instruction")):
        parts = [f"{name} {row['success']:.2f} ({row['episodes']})" for name, row in report[key].items()]
        print(f"  per {title:<11} " + ", ".join(parts))
    for path in report.get("videos", []):
        print(f"  video {path}")


def compare(args: argparse.Namespace) -> int:
    """``--compare``: the markdown table, and the PNG with ``--plot``."""
    runs = [Path(path).resolve() for path in args.compare]
    twice = sorted({str(path) for path in runs if runs.count(path) > 1})
    if twice:
        raise UserError(f"--compare lists {twice[0]} twice: give each run once", 2)
    if not args.plot:
        print(markdown_table(group([load_curve(path) for path in args.compare])))
        return 0
    target = Path(args.plot)
    check_separate(target, [Path(path) for path in args.compare], "--plot")
    check_own_place(target, "--plot")
    with locking.exclusive(target, "a figure"):
        check_new_file(target, "--plot", args.overwrite)
        groups = group([load_curve(path) for path in args.compare])
        print(markdown_table(groups))
        print(f"curves written to {plot(groups, target)}")
    return 0


POLICY_ONLY = ("mode", "episodes", "num_objects", "seed", "video", "backend", "address", "workers")


def check_options(args: argparse.Namespace, given: set[str]) -> None:
    """Refuse options that do not apply to what is evaluated."""
    if not args.policy:
        refuse_options(given, POLICY_ONLY, "without --policy")
    if not args.hipss:
        refuse_options(given, ("dataset", "root"), "without --hipss")
    if not args.compare:
        refuse_options(given, ("plot",), "without --compare")
    else:
        refuse_options(given, ("out", "json", "threads", "device"), "to --compare")
    if not args.plot and not args.out and not args.video:
        refuse_options(given, ("overwrite",), "without --plot, --out or --video")
    if args.hipss and not args.dataset:
        raise UserError("--hipss needs --dataset DATA", 2)
    if args.backend != "ray":
        refuse_options(given, ("address",), "without --backend ray")


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``lanro-eval``."""
    return run_main(
        build_parser(),
        argv,
        _main,
        (DatasetError, CheckpointError, AgentCheckpointError, RunError, ClusterError),
        lambda args: "nothing was written: rerun the command",
    )


def _main(args: argparse.Namespace, given: set[str]) -> int:
    check_options(args, given)
    if args.compare:
        return compare(args)
    out = evaluation_dir(args)
    if out is None:
        report = evaluate(args, None)
    else:
        inputs = [Path(args.policy)] if args.policy else [Path(args.hipss)]
        if args.dataset:
            inputs.append(resolve(args.dataset, data_root(args.root)))
        check_separate(out, inputs)
        check_own_place(out, into=True, replacing="evaluation")
        with locking.exclusive(out, "an evaluation"):
            clean_leftovers(out)
            check_new_evaluation(out, args.overwrite)
            report = write_evaluation(out, lambda directory: evaluate(args, directory))
    if args.json:
        print(json.dumps(report, indent=2))
    elif args.policy:
        print_policy_table(report)
    else:
        print_table(report)
    if out is not None and not args.json:
        print(f"  summary written to {out / SUMMARY_FILE}")
    return 0


def evaluation_dir(args: argparse.Namespace) -> Path | None:
    """Where the evaluation is written: ``--out``; with ``--video`` and no ``--out`` a folder of its
    own under ``evals/``, named after the policy, mode and seed set (never one shared by every
    evaluation); else nowhere."""
    if args.out:
        return Path(args.out)
    if not args.video:
        return None
    policy = Path(args.policy).resolve()
    if policy.name == "agent":
        policy = policy.parent
    label = policy.name
    if policy.name in ("best", "latest") and policy.parent.name == "checkpoints":
        label = f"{policy.parent.parent.name}-{policy.name}"
    mode = f"-{args.mode}" if args.mode else ""
    return Path("evals") / f"{label}{mode}-seed{args.seed}"


def evaluate(args: argparse.Namespace, directory: Path | None) -> dict:
    """The report of the policy or HIPSS model, with ``--video``'s files under ``directory``."""
    with torch_threads(args.threads):
        if args.policy:
            mode = args.mode or load_agent(resolve_checkpoint(args.policy))[1].get("mode", "default")
            return evaluate_policy(
                args.policy,
                mode,
                args.episodes,
                args.num_objects,
                args.seed,
                videos=args.video,
                video_dir=directory / VIDEOS_DIR if directory is not None else None,
                backend=args.backend,
                address=args.address,
                workers=args.workers,
                device=args.device,
            )
        checkpoint = load_checkpoint(args.hipss)
        checkpoint.model.to(args.device)
        dataset = LanroDataset(resolve(args.dataset, data_root(args.root)))
        return evaluate_hipss(checkpoint, dataset)


def check_new_file(path: Path, option: str, overwrite: bool) -> None:
    """Refuse to replace an existing file unless ``overwrite``, and never anything but a regular file
    (a directory, a FIFO, a device or a socket)."""
    if path.is_dir():
        raise UserError(f"{option}: {path} is a directory: give the path of a file")
    if path.exists() and not path.is_file() and not path.is_symlink():
        raise UserError(
            f"{option}: {path} is not a regular file (a FIFO, device or socket): only files are written "
            "and replaced; give the path of a file"
        )
    if (path.exists() or path.is_symlink()) and not overwrite:
        raise UserError(f"{path} already exists: choose another {option} or pass --overwrite")


def check_new_evaluation(out: Path, overwrite: bool) -> None:
    """An evaluation is written to a new (or empty) directory, or with ``overwrite`` replaces an
    earlier evaluation there (never a directory that holds files it did not write)."""
    if out.is_symlink() or (out.exists() and not out.is_dir()):
        raise UserError(f"--out {out} is a file: give a directory for the evaluation")
    if out.is_dir() and any(out.iterdir()):
        if not overwrite:
            raise UserError(f"{out} already exists: choose another --out or pass --overwrite")
        check_replaceable(out, "evaluation")


def write_evaluation(out: Path, evaluate_into: Callable[[Path], dict]) -> dict:
    """Run ``evaluate_into(directory)`` on a fresh hidden directory beside ``out``, write its report as
    ``summary.json`` there, then swap the directory in for ``out`` whole: an interrupted or failed
    evaluation leaves nothing, and an earlier evaluation's videos never stay beside a new summary. The
    report's video paths name their place in ``out``."""
    report: dict = {}

    def build(directory: Path) -> None:
        report.update(evaluate_into(directory))
        if report.get("videos"):
            report["videos"] = [str(out / Path(path).relative_to(directory)) for path in report["videos"]]
        write_file(directory / SUMMARY_FILE, (json.dumps(report, indent=2) + "\n").encode("utf-8"))

    write_directory(out, build)
    return report


if __name__ == "__main__":
    raise SystemExit(main())
