"""``lanro-relabel``: turn a dataset into a new one augmented with hindsight instructions."""

from __future__ import annotations

import argparse
import sys
from contextlib import ExitStack
from pathlib import Path

from lanro import locking
from lanro.atomic import clean_leftovers
from lanro.commands import (
    EXIT_GATE,
    LanroArgumentParser,
    UserError,
    finite_float,
    positive_float,
    positive_int,
    probability,
    refuse_options,
    run_main,
    seed_value,
)
from lanro.datasets.errors import DatasetError
from lanro.datasets.paths import data_root, dataset_output, resolve
from lanro.datasets.reader import LanroDataset
from lanro.datasets.writer import check_new_dataset
from lanro.devices import add_device_argument
from lanro.hindsight.relabelling import (
    DEFAULT_K,
    DEFAULT_STRATEGY,
    PAPER_K,
    PAPER_STRATEGY,
    REWARD_ACHIEVED,
    REWARD_OTHER,
    REWARD_RULES,
    RelabelConfig,
    Strategy,
)
from lanro.hipss.checkpoint import CheckpointError, HipssCheckpoint, load_checkpoint, save_checkpoint
from lanro.hipss.metrics import MEANING_GATE, format_metrics, instruction_metrics
from lanro.hipss.sequences import SequenceBatcher, success_sequences
from lanro.hipss.training import HipssTrainConfig, TrainedHipss, predict, train_hipss
from lanro.ownership import check_own_place, check_replaceable, check_separate
from lanro.progress import progress_bar
from lanro.relabel.pipeline import HEIR, HIPSS, METHODS, relabel_dataset
from lanro.threads import torch_threads

PROG = "lanro-relabel"


class GateNotPassed(Exception):
    """The HIPSS model is not accurate enough to relabel with."""


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``lanro-relabel``."""
    defaults = HipssTrainConfig()
    parser = LanroArgumentParser(
        prog=PROG,
        description="Write a new dataset holding a dataset's episodes plus transitions relabelled with "
        "hindsight instructions: HEIR uses the expert signal recorded in the dataset, HIPSS predicts "
        "the instruction from the states at each wrong-object contact (training the model first "
        "unless --model is given). The input dataset is never modified.",
        epilog="examples:\n"
        "  lanro-relabel --with heir  --in data/cs-noisy --out data/cs-heir\n"
        "  lanro-relabel --with hipss --in data/cs-noisy --out data/cs-hipss\n"
        "  lanro-relabel --with hipss --model runs/hipss-cs-noisy --in data/cs-other \\\n"
        "                --out data/cs-other-hipss",
    )
    parser.add_argument("--with", dest="method", choices=METHODS, required=True, help="relabelling method")
    parser.add_argument(
        "--in", dest="source", required=True, help="input dataset (path or name under --root)"
    )
    parser.add_argument(
        "--out", required=True, help="dataset to create: a name (under the data root) or a path"
    )
    parser.add_argument("--root", help="data root for dataset names (default $LANRO_DATA_ROOT or ./data)")
    parser.add_argument(
        "--overwrite", action="store_true", help="replace an existing --out (and --save-model)"
    )
    group = parser.add_argument_group("replay strategy (docs/relabelling.md)")
    group.add_argument(
        "--strategy",
        choices=[s.value for s in Strategy],
        default=DEFAULT_STRATEGY.value,
        help=f"which steps: final (default) the signal step and up to --k before it, so with --k "
        f"{DEFAULT_K} the whole approach to the object touched; {PAPER_STRATEGY.value} (the paper's, with "
        f"--k {PAPER_K}) up to "
        "--k drawn from the signal step on; episode up to --k drawn from the start to the signal step",
    )
    group.add_argument(
        "--k",
        type=positive_int,
        default=DEFAULT_K,
        help=f"transitions per episode (default {DEFAULT_K}; the paper's: {PAPER_K})",
    )
    group.add_argument(
        "--reward-achieved",
        type=finite_float,
        default=REWARD_ACHIEVED,
        help="reward at the achieving step",
    )
    group.add_argument(
        "--reward-other", type=finite_float, default=REWARD_OTHER, help="reward at other steps"
    )
    group.add_argument(
        "--relabel-reward",
        choices=REWARD_RULES,
        default="held",
        help="held (default): --reward-achieved at the achieving step and at every relabelled step at "
        "which the goal's object is still touched and the scene undisturbed, the environment's own "
        "reward for that goal (needs a dataset that records the objects each step achieved); signal "
        "(the paper's): at the achieving step only (docs/relabelling.md#the-reward-rule)",
    )
    group.add_argument(
        "--seed", type=seed_value, default=0, help="seed for step choice, gating and HIPSS training"
    )
    heir = parser.add_argument_group("HEIR")
    heir.add_argument(
        "--hindsight-prob",
        type=probability,
        default=1.0,
        help="keep each recorded expert signal with this probability (the paper: 0.25)",
    )
    hipss = parser.add_argument_group("HIPSS")
    hipss.add_argument("--model", help="use this trained HIPSS model directory instead of training one")
    hipss.add_argument(
        "--save-model", help="where to save the trained model (default runs/hipss-<input name>)"
    )
    hipss.add_argument("--epochs", type=positive_int, default=defaults.epochs, help="maximum epochs")
    hipss.add_argument(
        "--patience",
        type=positive_int,
        default=defaults.patience,
        help="stop after this many epochs without progress",
    )
    hipss.add_argument(
        "--learning-rate",
        "--lr",
        type=positive_float,
        default=defaults.learning_rate,
        help="Adam learning rate",
    )
    hipss.add_argument(
        "--threads", type=positive_int, default=defaults.threads, help="torch threads (default 1)"
    )
    hipss.add_argument(
        "--gate",
        "--hipss-gate",
        type=probability,
        default=MEANING_GATE,
        help="held-out free-running meaning accuracy the model needs before it relabels",
    )
    hipss.add_argument("--force", action="store_true", help="relabel even when the model misses the gate")
    add_device_argument(hipss, "HIPSS training and prediction")
    return parser


def train_model(source: LanroDataset, args: argparse.Namespace, save_to: Path) -> HipssCheckpoint:
    """Train HIPSS on the source's successful episodes and save it."""
    config = HipssTrainConfig(
        epochs=args.epochs,
        patience=args.patience,
        learning_rate=args.learning_rate,
        seed=args.seed,
        threads=args.threads,
        device=str(args.device),
    )
    bar = progress_bar(config.epochs, "epoch", "train HIPSS")

    def on_epoch(row: dict) -> None:
        bar.update(1)
        bar.set_postfix(
            loss=f"{row['loss']:.3f}", held_out_meaning=f"{row['val_meaning']:.3f}", refresh=False
        )

    try:
        trained = train_hipss(source, config, on_epoch)
    finally:
        bar.close()
    print(
        f"HIPSS trained on {trained.train_episodes} successful episodes in {trained.seconds:.0f} s "
        f"(best epoch {trained.best_epoch} of {trained.epochs_run}); held out "
        f"({trained.validation_episodes}): {format_metrics(trained.validation)}"
    )
    return save_checkpoint(
        trained.model,
        trained.language,
        save_to,
        training_record(source, config, trained),
        overwrite=args.overwrite,
        observation_version=source.environment.observation_version,
    )


def training_record(source: LanroDataset, config: HipssTrainConfig, trained: TrainedHipss) -> dict:
    """What the checkpoint records about its training."""
    return {
        "training": {
            "dataset": source.name,
            "dataset_fingerprint": source.fingerprint,
            "config": config.as_dict(),
            "train_episodes": trained.train_episodes,
            "validation_episodes": trained.validation_episodes,
            "best_epoch": trained.best_epoch,
            "epochs_run": trained.epochs_run,
            "seconds": round(trained.seconds, 1),
        },
        "validation": trained.validation,
    }


def model_accuracy(model: HipssCheckpoint, source: LanroDataset) -> dict:
    """Held-out free-running accuracy: the recorded one when the model was trained on this dataset,
    else measured on all of this dataset's successful episodes (none of which it saw)."""
    if model.meta.get("training", {}).get("dataset_fingerprint") == source.fingerprint:
        return model.meta["validation"]
    sequences = success_sequences(source)
    predicted = predict(model.model, SequenceBatcher(source), sequences, model.language)
    return instruction_metrics(predicted, sequences.targets, model.language)


HIPSS_TRAINING = ("save_model", "epochs", "patience", "learning_rate")
HIPSS_ONLY = ("model", *HIPSS_TRAINING, "threads", "gate", "force", "device")


def check_options(args: argparse.Namespace, given: set[str]) -> None:
    """Refuse options that do not apply to the chosen method."""
    if args.method == HEIR:
        refuse_options(given, HIPSS_ONLY, "to --with heir (they are options of --with hipss)")
    else:
        refuse_options(given, ("hindsight_prob",), "to --with hipss: it gates the expert's signal (HEIR)")
        if args.model:
            refuse_options(given, HIPSS_TRAINING, "with --model: the model is already trained")


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``lanro-relabel``."""
    return run_main(
        build_parser(),
        argv,
        _main,
        (DatasetError, CheckpointError),
        lambda args: f"{args.out} was not created (the input is untouched): rerun the command",
    )


def _main(args: argparse.Namespace, given: set[str]) -> int:
    check_options(args, given)
    config = RelabelConfig(
        strategy=args.strategy,
        k=args.k,
        reward_achieved=args.reward_achieved,
        reward_other=args.reward_other,
        seed=args.seed,
        reward_rule=args.relabel_reward,
    )
    out = dataset_output(args.out, data_root(args.root))
    args.out = str(out)
    source = LanroDataset(resolve(args.source, data_root(args.root)))
    if source.shapes.relabel:  # its relabelled copies would be copied again, its episodes twice
        origins = ", ".join(entry["name"] for entry in source.parents) or "another dataset"
        raise DatasetError(
            f"--in {source.path} already holds relabelled episodes (derived from {origins}): relabelling "
            "it again would add its episodes a second time; relabel the original dataset instead"
        )
    if config.reward_rule == "held" and not source.shapes.objects:
        raise UserError(
            f"the held reward rule (the default) needs the objects each step achieved, which {source.path} "
            "does not record (it was written before datasets recorded them): pass --relabel-reward "
            "signal (the paper's rule), or collect it again"
        )
    if out.resolve() == source.path.resolve():
        raise UserError("--out is the input dataset: relabelling writes a new dataset, choose another --out")
    check_separate(out, [source.path])
    check_own_place(out)
    check_new_dataset(out, args.overwrite)
    with ExitStack() as stack:
        if args.method == HIPSS and not args.model:
            save_to = model_directory(args, source)
            check_separate(save_to, [source.path, out], "--save-model")
            check_own_place(save_to, "--save-model")
            stack.enter_context(locking.exclusive(save_to, "a HIPSS model"))
            clean_leftovers(save_to)
            if (save_to.exists() or save_to.is_symlink()) and not args.overwrite:
                raise CheckpointError(
                    f"{save_to} already exists: reuse it with --model {save_to}, choose --save-model, "
                    "or pass --overwrite"
                )
            check_replaceable(save_to, "HIPSS model")
        stack.enter_context(torch_threads(args.threads))
        try:
            report = run(source, out, args, config)
        except GateNotPassed as error:
            raise UserError(str(error), EXIT_GATE) from None
    print("\n".join(report.lines()))
    return 0


def model_directory(args: argparse.Namespace, source: LanroDataset) -> Path:
    """Where a newly trained model is saved."""
    return Path(args.save_model or Path("runs") / f"hipss-{source.name}")


def run(source: LanroDataset, out: Path, args: argparse.Namespace, config: RelabelConfig):
    """Load or train the model if needed, check the gate, relabel."""
    model, accuracy = None, None
    if args.method == HIPSS:
        if args.model:
            model = load_checkpoint(args.model)
            model.model.to(args.device)
            model.check_fits(
                source.vocabulary,
                source.shapes.state,
                str(source.path),
                source.environment.observation_version,
            )
        else:
            save_to = model_directory(args, source)
            model = train_model(source, args, save_to)
            print(f"HIPSS model saved to {save_to} [{model.fingerprint}]")
        accuracy = model_accuracy(model, source)
        if accuracy["meaning"] < args.gate and not args.force:
            kept = (
                f"; the model is kept at {model.path}: relabel with it anyway with --model {model.path} "
                "--force, or retrain into it with --overwrite"
                if not args.model
                else ""
            )
            raise GateNotPassed(
                f"the HIPSS model reaches {accuracy['meaning']:.3f} held-out meaning accuracy, below the "
                f"gate {args.gate}: collect more successful episodes, train with more patience "
                f"(--patience, --epochs), or pass --force to relabel anyway{kept}"
            )
    bar = progress_bar(source.num_episodes, "ep", f"relabel {args.method}")
    try:
        return relabel_dataset(
            source,
            out,
            args.method,
            config,
            hindsight_prob=args.hindsight_prob,
            model=model,
            model_accuracy=accuracy,
            overwrite=args.overwrite,
            progress=bar.update,
            command=" ".join([PROG, *sys.argv[1:]]),
        )
    finally:
        bar.close()


if __name__ == "__main__":
    raise SystemExit(main())
