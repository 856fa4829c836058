"""``lanro-train``: language-conditioned SAC, offline from datasets or online in the environment."""

from __future__ import annotations

import argparse
import dataclasses
import os
import shutil
from pathlib import Path

from lanro import locking
from lanro.agent.checkpoint import AgentCheckpointError
from lanro.agent.lcsac import BC_ON, SacConfig
from lanro.commands import (
    LanroArgumentParser,
    UserError,
    finite_float,
    float_in,
    given_options,
    int_at_least,
    int_in,
    non_negative_float,
    positive_float,
    positive_int,
    probability,
    refuse_options,
    run_command,
    seed_value,
)
from lanro.datasets.errors import DatasetError
from lanro.datasets.paths import data_root, dataset_output, resolve
from lanro.datasets.provenance import check_disjoint
from lanro.datasets.reader import LanroDataset
from lanro.datasets.writer import check_new_dataset
from lanro.devices import add_device_argument
from lanro.env.language import INSTRUCTION_LENGTH
from lanro.env.layout import ObservationLayout
from lanro.env.modes import Mode
from lanro.env.reach import MAX_OBJECTS
from lanro.env.robot import ACTION_SIZE
from lanro.hindsight.relabelling import PAPER_K, PAPER_STRATEGY, Strategy
from lanro.hipss.checkpoint import CheckpointError
from lanro.ownership import check_own_place, check_separate
from lanro.runtime.cluster import BACKENDS, ClusterError, address_value
from lanro.runtime.run_dir import RunDirectory, RunError
from lanro.train.console import PROG, closing_lines, finished, resume_point, run_offline, run_online
from lanro.train.dataset_source import check_trainable_together
from lanro.train.memory import check_fits, replay_bytes, update_bytes
from lanro.train.offline import OFFLINE_BC_ON, OFFLINE_BC_WEIGHT, OfflineConfig
from lanro.train.online import (
    HINDSIGHT_MODES,
    ONLINE_TARGET_ENTROPY,
    OnlineConfig,
    check_prefill,
)

# The paper's settings (docs/training.md): 16 workers, one critic, 1 M replay, epochs per mode.
PAPER_EPOCHS = {"default": 20, "color": 30, "shape": 30, "colorshape": 50}
PAPER_LOOP = {"cycles": 50, "episodes_per_worker": 2, "updates_per_cycle": 30}
# The defaults: the sample-efficient loop of docs/results.md (16 episodes per worker per cycle, 4x the
# paper's updates per env step), and a quarter of the paper's env steps per mode (400 k / 600 k / 600 k
# / 1 M at 40,000 per epoch on 2 workers).
DEFAULT_LOOP = {"cycles": 25, "episodes_per_worker": 16, "updates_per_cycle": 120}
QUARTER_EPOCHS = {"default": 10, "color": 15, "shape": 15, "colorshape": 25}


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``lanro-train``."""
    parser = LanroArgumentParser(
        prog=PROG,
        description="Train language-conditioned SAC (LCSAC) offline on datasets or online in the LANRO "
        "environment, with optional hindsight relabelling (HEIR, HIPSS). A run directory gets the resolved "
        "config, metrics.jsonl and checkpoints; --resume continues it.",
        epilog="examples:\n"
        "  lanro-train --online --mode colorshape --hindsight hipss --seed 1 --out runs/cs-hipss-1\n"
        "  lanro-train --online --mode default --prefill data/def-noisy --out runs/def-lcsac\n"
        "  lanro-train --offline --dataset data/cs-heir --out runs/cs-heir-offline\n"
        "  lanro-train --resume runs/cs-hipss-1",
    )
    kind = parser.add_mutually_exclusive_group(required=True)
    kind.add_argument("--online", action="store_true", help="train in the environment with rollout workers")
    kind.add_argument("--offline", action="store_true", help="train from datasets only")
    kind.add_argument("--resume", metavar="RUN", help="continue the run in this directory")
    parser.add_argument("--out", help="run directory to create (default runs/<mode>-<hindsight>-<seed>)")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing run directory")
    parser.add_argument("--seed", type=seed_value, default=0)
    parser.add_argument(
        "--threads",
        type=positive_int,
        help="torch threads (default 1: a second one is up to 1.5x faster on an idle machine and 6x "
        "slower beside other work; docs/benchmarks.md)",
    )
    add_device_argument(parser, "the learner and HIPSS (rollouts run on the CPU)")
    parser.add_argument("--tensorboard", action="store_true", help="also write TensorBoard event files")
    parser.add_argument(
        "--eval-episodes", type=positive_int, default=20, help="episodes per evaluation, online and offline"
    )
    parser.add_argument("--root", help="data root for dataset names (default $LANRO_DATA_ROOT or ./data)")
    sac = parser.add_argument_group("LCSAC (docs/training.md)")
    sac.add_argument("--preset", choices=["paper"], help="the paper's hyperparameters (docs/training.md)")
    sac.add_argument("--batch-size", type=positive_int, default=1024)
    sac.add_argument(
        "--gamma", type=float_in(0.0, 1.0, high_open=True), default=0.98, help="discount in [0, 1)"
    )
    sac.add_argument(
        "--lr",
        "--learning-rate",
        type=positive_float,
        default=1e-3,
        help="actor, critic and temperature learning rate",
    )
    sac.add_argument("--alpha", type=positive_float, help="fixed temperature (default: auto-tuned)")
    sac.add_argument(
        "--target-entropy",
        type=finite_float,
        help="the policy entropy the auto-tuned temperature steers towards (default online 0, offline "
        "and --preset paper -|A| = -3; higher keeps exploring longer; not with --alpha)",
    )
    sac.add_argument(
        "--hidden-layers",
        type=positive_int,
        default=1,
        help="256-unit hidden layers of the actor and critics after the joint one (1: the paper's)",
    )
    sac.add_argument(
        "--language-gate",
        action="store_true",
        help="the instruction scales each observation feature of the actor and critics (a gate per "
        "feature, starting at 1), instead of only joining them",
    )
    sac.add_argument(
        "--critics",
        type=positive_int,
        help="critics, each with a target copy (default 2; --preset paper: 1, the paper's; more than "
        "--target-critics: an ensemble whose target is the minimum over a random subset and whose actor "
        "follows the mean, as REDQ)",
    )
    sac.add_argument(
        "--target-critics",
        type=positive_int,
        help="target critics the Bellman target takes its minimum over, drawn at random each update "
        "when --critics is larger (default: 2, or the critics when fewer; at most --critics)",
    )
    sac.add_argument("--single-critic", action="store_true", help="one critic, as the paper: --critics 1")
    sac.add_argument("--one-hot", action="store_true", help="one-hot words instead of learned embeddings")
    sac.add_argument(
        "--bc-weight",
        type=non_negative_float,
        help=f"behaviour-cloning weight (offline default {OFFLINE_BC_WEIGHT:g}, online 0)",
    )
    sac.add_argument(
        "--bc-normalise",
        action="store_true",
        help="divide the SAC part of the actor loss by the batch's mean |Q|, as TD3+BC (whose weighting "
        "is --bc-weight 0.4 here)",
    )
    sac.add_argument(
        "--bc-on",
        choices=BC_ON,
        help="the transitions behaviour cloning imitates: achieving (the offline default): only those "
        "of episodes that achieve their instruction (the successful episodes and every relabelled "
        "transition), so failures teach the critic but are not imitated; all: every "
        "transition (online default; online, with --bc-weight, achieving is self-imitation)",
    )
    online = parser.add_argument_group("online")
    online.add_argument("--mode", choices=[m.value for m in Mode], default="default", help="instruction mode")
    online.add_argument("--num-objects", type=int_in(1, MAX_OBJECTS), default=2)
    online.add_argument("--hindsight", choices=HINDSIGHT_MODES, default="none")
    online.add_argument(
        "--hindsight-prob", type=probability, default=0.25, help="expert-signal gating (paper 0.25)"
    )
    online.add_argument(
        "--workers",
        type=int_at_least(0),
        default=2,
        help="rollout worker processes (or Ray actors); 0 rolls out in this process, between updates",
    )
    online.add_argument(
        "--backend",
        choices=BACKENDS,
        help="rollout workers as local processes (default) or Ray actors, learner here",
    )
    online.add_argument(
        "--address",
        type=address_value,
        help="with --backend ray: the cluster (auto, local, host:port, ray://host:port; default: local "
        "instance)",
    )
    online.add_argument(
        "--epochs",
        type=positive_int,
        help="epochs (default: a quarter of the paper's env steps, 10 / 15 / 15 / 25 for Default / Color / "
        "Shape / ColorShape; --preset paper: 20 / 30 / 30 / 50; with --resume: extend to this many)",
    )
    online.add_argument("--cycles", type=positive_int, help="cycles per epoch (25; --preset paper: 50)")
    online.add_argument(
        "--episodes-per-worker",
        type=positive_int,
        help="episodes per worker per cycle (16; --preset paper: 2)",
    )
    online.add_argument(
        "--updates-per-cycle", type=positive_int, help="gradient updates per cycle (120; --preset paper: 30)"
    )
    online.add_argument("--replay-size", type=positive_int, default=1_000_000)
    online.add_argument(
        "--strategy",
        choices=[s.value for s in Strategy],
        default=PAPER_STRATEGY.value,
        help=f"HEIR/HIPSS replay strategy (default {PAPER_STRATEGY.value}, the paper's)",
    )
    online.add_argument(
        "--n-step",
        type=positive_int,
        default=1,
        help="m-step returns of up to this many steps, cut at the episode's end (1: one-step, the paper's)",
    )
    online.add_argument(
        "--relabel-share",
        choices=["capped", "fixed"],
        default="fixed",
        help="fixed (the default, and the authors' trainer): always --relabel-ratio of a batch once any "
        "relabelled transition exists; capped: never more relabelled slots than relabelled transitions",
    )
    online.add_argument(
        "--relabel-reward",
        choices=["signal", "held"],
        default="signal",
        help="signal (the paper's): a relabelled goal is rewarded at the signal step only; held: also at "
        "every step where the named object is still touched and the scene undisturbed",
    )
    online.add_argument(
        "--k",
        type=positive_int,
        default=PAPER_K,
        help=f"relabelled transitions per hindsight episode, as lanro-relabel --k (default {PAPER_K}, "
        "the paper's)",
    )
    online.add_argument(
        "--relabel-ratio",
        type=probability,
        help="share of every batch drawn from the relabelled transitions (online default 0.25; with "
        "--relabel-share capped, less while fewer exist; offline default: uniform draws)",
    )
    online.add_argument(
        "--hipss-gate",
        type=probability,
        default=0.7,
        help="held-out meaning accuracy HIPSS must reach before its labels are used (default: 0.7)",
    )
    online.add_argument("--prefill", action="append", default=[], help="dataset to start the replay with")
    online.add_argument(
        "--record",
        help="also save the run's training episodes as a dataset: a name (under the data root) or a path",
    )
    offline = parser.add_argument_group("offline")
    offline.add_argument("--dataset", action="append", default=[], help="dataset to learn from (repeatable)")
    defaults = OfflineConfig(datasets=())
    offline.add_argument(
        "--steps",
        type=positive_int,
        default=defaults.steps,
        help=f"gradient updates (default {defaults.steps:,})",
    )
    offline.add_argument(
        "--eval-every",
        type=positive_int,
        default=defaults.eval_every,
        help=f"updates between evaluations (default {defaults.eval_every:,})",
    )
    return parser


def critic_count(args: argparse.Namespace) -> int:
    """How many critics: --single-critic or --critics as given, else the preset's (the paper's one) or 2."""
    if args.single_critic:
        return 1
    if args.critics is not None:
        return args.critics
    return 1 if args.preset == "paper" else 2


def sac_config(args: argparse.Namespace, offline: bool) -> SacConfig:
    """The SAC settings from the command line."""
    bc = args.bc_weight if args.bc_weight is not None else (OFFLINE_BC_WEIGHT if offline else 0.0)
    target_entropy = args.target_entropy
    if target_entropy is None and args.alpha is None and not offline and args.preset != "paper":
        target_entropy = ONLINE_TARGET_ENTROPY
    config = SacConfig(
        gamma=args.gamma,
        actor_lr=args.lr,
        critic_lr=args.lr,
        alpha_lr=args.lr,
        batch_size=args.batch_size,
        alpha=args.alpha,
        target_entropy=target_entropy,
        critics=critic_count(args),
        target_critics=args.target_critics,
        one_hot=args.one_hot,
        bc_weight=bc,
        bc_normalise=args.bc_normalise,
        hidden_layers=args.hidden_layers,
        language_gate=args.language_gate,
    )
    if args.preset == "paper":
        config = dataclasses.replace(config, clip_target=False)
    return config


OFFLINE_ONLY = ("dataset", "steps", "eval_every")
ONLINE_ONLY = (
    "mode",
    "num_objects",
    "hindsight",
    "hindsight_prob",
    "workers",
    "epochs",
    "cycles",
    "episodes_per_worker",
    "updates_per_cycle",
    "replay_size",
    "strategy",
    "k",
    "n_step",
    "relabel_share",
    "relabel_reward",
    "hipss_gate",
    "prefill",
    "record",
)
RESUMABLE = ("resume", "epochs", "steps", "backend", "address", "tensorboard", "root", "device")


def check_options(args: argparse.Namespace, given: set[str]) -> None:
    """Refuse options that do not apply to the chosen trainer, hindsight mode or backend."""
    if args.resume:
        kept = sorted(given - set(RESUMABLE))
        refuse_options(given, kept, "with --resume: a resumed run keeps its saved settings")
        return
    if args.alpha is not None:
        refuse_options(given, ("target_entropy",), "with --alpha (a fixed temperature is not tuned)")
    if args.single_critic:
        refuse_options(given, ("critics",), "with --single-critic (it means --critics 1)")
    if args.target_critics is not None and args.target_critics > critic_count(args):
        raise UserError(
            f"--target-critics {args.target_critics} is more than the {critic_count(args)} critics: the "
            "target takes its minimum over some of them, so give at most --critics",
            2,
        )
    if args.offline:
        refuse_options(given, (*ONLINE_ONLY, "backend", "address"), "to --offline (options of --online)")
        return
    refuse_options(given, OFFLINE_ONLY, "to --online (options of --offline)")
    if not args.bc_weight:
        refuse_options(
            given, ("bc_on",), "online without --bc-weight (online there is no cloning by default)"
        )
    if args.hindsight == "none":
        refuse_options(
            given,
            ("strategy", "k", "relabel_ratio", "relabel_share", "relabel_reward"),
            "with --hindsight none",
        )
    if args.hindsight not in ("heir", "heir+hipss"):
        refuse_options(given, ("hindsight_prob",), f"with --hindsight {args.hindsight} (it gates HEIR)")
    if args.hindsight not in ("hipss", "heir+hipss"):
        refuse_options(given, ("hipss_gate",), f"with --hindsight {args.hindsight} (it gates HIPSS)")
    if args.backend != "ray":
        refuse_options(given, ("address",), "without --backend ray")


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``lanro-train``."""
    parser = build_parser()
    args = parser.parse_args(argv)
    given = given_options(parser, argv)
    state: dict = {"run": None}

    def interrupted() -> str:
        run = state["run"]
        if run is not None and run.resumable():
            return f"continue with: lanro-train --resume {run.path}"
        return "no checkpoint was written: rerun the command"

    return run_command(
        PROG,
        lambda: _main(args, given, state),
        (DatasetError, RunError, CheckpointError, AgentCheckpointError, ClusterError),
        interrupted,
    )


def new_config(
    args: argparse.Namespace,
) -> tuple[OfflineConfig | OnlineConfig, str, list[Path], list[LanroDataset]]:
    """The configuration of a new run, its directory, and its input datasets' paths and the datasets
    (offline, or prefill), read and verified."""
    root = data_root(args.root)
    if args.offline:
        if not args.dataset:
            raise UserError("--offline needs at least one --dataset", 2)
        paths = [resolve(d, root) for d in args.dataset]
        refuse_twice(paths, "--dataset")
        datasets = read_verified(paths)
        check_trainable_together(datasets)
        config: OfflineConfig | OnlineConfig = offline_config(args, paths, datasets[0].content["mode"])
        out = args.out or f"runs/offline-{os.path.basename(config.datasets[0])}-{args.seed}"
        return config, out, paths, datasets
    paper = args.preset == "paper"
    epochs = args.epochs or (PAPER_EPOCHS if paper else QUARTER_EPOCHS)[args.mode.lower()]
    loop = {
        name: getattr(args, name) if getattr(args, name) is not None else value
        for name, value in (PAPER_LOOP if paper else DEFAULT_LOOP).items()
    }
    workers = 16 if paper and args.workers == 2 else args.workers
    paths = [resolve(d, root) for d in args.prefill]
    refuse_twice(paths, "--prefill")
    config = OnlineConfig(
        mode=args.mode,
        num_objects=args.num_objects,
        hindsight=args.hindsight,
        hindsight_prob=args.hindsight_prob,
        workers=workers,
        epochs=epochs,
        **loop,
        eval_episodes=args.eval_episodes,
        replay_size=args.replay_size,
        strategy=args.strategy,
        k=args.k,
        n_step=args.n_step,
        relabel_share=args.relabel_share,
        relabel_reward=args.relabel_reward,
        relabel_ratio=args.relabel_ratio if args.relabel_ratio is not None else 0.25,
        hipss_gate=args.hipss_gate,
        bc_on=args.bc_on or "all",
        prefill=tuple(str(path) for path in paths),
        record=str(dataset_output(args.record, root)) if args.record else None,
        seed=args.seed,
        threads=args.threads or 1,
        backend=args.backend or "local",
        address=args.address,
        sac=sac_config(args, offline=False),
    )
    datasets = read_verified(paths)
    for dataset in datasets:
        check_prefill(dataset, config)
    check_disjoint(datasets, "prefill with")
    return config, args.out or f"runs/{config.mode}-{config.hindsight}-{args.seed}", paths, datasets


def offline_config(args: argparse.Namespace, paths: list[Path], mode: str) -> OfflineConfig:
    """The config of a new offline run on the datasets at ``paths``, collected in ``mode``, with every
    default applied (the datasets themselves are not read)."""
    return OfflineConfig(
        datasets=tuple(str(path) for path in paths),
        steps=args.steps,
        eval_every=args.eval_every,
        eval_episodes=args.eval_episodes,
        seed=args.seed,
        threads=args.threads or 1,
        relabel_ratio=args.relabel_ratio,
        mode=mode,
        bc_on=args.bc_on or OFFLINE_BC_ON,
        sac=sac_config(args, offline=True),
    )


def check_memory(config: OfflineConfig | OnlineConfig, device) -> None:
    """Refuse a batch or a replay buffer larger than the memory there is (before anything is written)."""
    sac = config.sac
    needed = update_bytes(sac.batch_size, sac.critics, sac.hidden_layers)
    check_fits(needed, f"--batch-size {sac.batch_size}", "use a smaller --batch-size", device)
    if isinstance(config, OnlineConfig):
        size = ObservationLayout(Mode.parse(config.mode), config.num_objects).size
        needed = replay_bytes(config.replay_size, size, ACTION_SIZE, INSTRUCTION_LENGTH)
        check_fits(needed, f"--replay-size {config.replay_size:,}", "use a smaller --replay-size")


def refuse_twice(paths: list[Path], option: str) -> None:
    """A usage error when one dataset is given twice (by two names, or through a link)."""
    resolved = [path.resolve() for path in paths]
    for index, path in enumerate(resolved):
        if path in resolved[:index]:
            raise UserError(f"{option} {paths[index]} is given twice: list each dataset once", 2)


def read_verified(paths: list[Path]) -> list[LanroDataset]:
    """The datasets, opened and read once, every data file verified while it is decoded (before
    anything is created or replaced); the trainers then use these objects."""
    datasets = [LanroDataset(path) for path in paths]
    for dataset in datasets:
        dataset.transitions()
    return datasets


def check_record(record: str | None, inputs: list[Path], out: Path, overwrite: bool) -> None:
    """``--record`` must be a new path (or, with ``--overwrite``, a dataset) apart from every input."""
    if record is None:
        return
    target = Path(record)
    check_separate(target, [*inputs, out], "--record")
    check_own_place(target, "--record")
    check_new_dataset(target, overwrite, "--record")


def _main(args: argparse.Namespace, given: set[str], state: dict) -> int:
    check_options(args, given)
    if args.resume:
        out = Path(args.resume)
        with locking.exclusive(out, "a training run"):
            run = RunDirectory.open(out)
            run.prepare_resume()
            state["run"] = run
            config = resumed_config(args, run, given)
            if isinstance(config, OnlineConfig) and config.record:
                check_record(config.record, [Path(p) for p in config.prefill], out, overwrite=True)
            return train(args, run, config, resume=run.has_checkpoint())
    config, out_name, inputs, datasets = new_config(args)
    check_memory(config, args.device)
    out = Path(out_name)
    check_separate(out, inputs)
    check_own_place(out)
    if isinstance(config, OnlineConfig):
        check_record(config.record, inputs, out, args.overwrite)
    with locking.exclusive(out, "a training run"):
        fingerprints = [dataset.fingerprint for dataset in datasets]
        run = RunDirectory.create(out, config.as_dict(), overwrite=args.overwrite, inputs=fingerprints)
        state["run"] = run
        try:
            return train(args, run, config, resume=False, datasets=datasets)
        except BaseException:
            if not run.resumable():  # nothing worth resuming: leave nothing behind
                shutil.rmtree(run.path, ignore_errors=True)
                state["run"] = None
            raise


def resumed_config(
    args: argparse.Namespace, run: RunDirectory, given: set[str] = frozenset()
) -> OfflineConfig | OnlineConfig:
    """The saved configuration of a run, with the changes ``--resume`` allows (``--epochs`` of an
    online run, ``--steps`` of an offline one, where the workers run)."""
    saved = run.config
    if saved["trainer"] == "offline" and (args.epochs is not None or args.backend is not None):
        raise UserError("--epochs and --backend apply to online runs: this run is offline", 2)
    if saved["trainer"] == "online" and "steps" in given:
        raise UserError("--steps applies to offline runs: this run is online (extend it with --epochs)", 2)
    try:
        if saved["trainer"] == "offline":
            config = OfflineConfig.from_dict(saved)
            if "steps" in given and args.steps != config.steps:
                done = run.progress()["updates"] if run.has_checkpoint() else 0
                if args.steps < done:
                    raise UserError(f"--steps {args.steps}: the run has already made {done} updates", 2)
                config = dataclasses.replace(config, steps=args.steps)
                run.save_config(config.as_dict())
            return config
        config = OnlineConfig.from_dict(saved)
    except (KeyError, TypeError, ValueError) as error:
        raise RunError(
            f"{run.path / 'config.json'} is damaged ({error}): the run cannot be resumed"
        ) from None
    changes: dict = {}
    if args.epochs is not None and args.epochs != config.epochs:
        done = run.progress()["epoch"] if run.has_checkpoint() else 0
        if args.epochs < done:
            raise UserError(f"--epochs {args.epochs}: the run has already finished {done} epochs", 2)
        changes["epochs"] = args.epochs
    if args.backend is not None:  # where the workers run does not change the results
        changes.update(backend=args.backend, address=args.address)
    if changes:
        config = dataclasses.replace(config, **changes)
        run.save_config(config.as_dict())
    return config


def train(
    args: argparse.Namespace,
    run: RunDirectory,
    config: OfflineConfig | OnlineConfig,
    resume: bool,
    datasets: list[LanroDataset] | None = None,
) -> int:
    """Run (or continue) the training and print the closing line. ``datasets``: the opened inputs of a
    new run (offline datasets, or prefill datasets online)."""
    if args.resume and not resume:
        print(f"{PROG}: {run.path} has no checkpoint yet: starting it from the beginning")
        run.truncate_metrics(-1)
    elif resume:
        print(f"{PROG}: {resume_point(run, config)}")
    if args.tensorboard:
        run.enable_tensorboard()
    if args.device.type != "cpu":
        print(f"{PROG}: the learner computes on {args.device}; rollouts run on the CPU")
    try:
        if resume and finished(run, config) and not getattr(config, "record", None):
            last = {}  # nothing to train: the closing line is its last evaluation's
        elif isinstance(config, OfflineConfig):
            last = run_offline(run, config, resume, datasets, args.device)
        else:
            last = run_online(run, config, resume, datasets, args.device)
    except RuntimeError as error:  # workers or the Ray cluster lost; the last checkpoint is intact
        if isinstance(error, ClusterError):
            raise
        if not run.resumable():
            raise UserError(f"{error}; no checkpoint was written: rerun the command") from None
        raise UserError(f"{error}; continue with: lanro-train --resume {run.path}") from None
    # a finished run resumed (to assemble its recording, or for nothing) closes with its last evaluation
    for line in closing_lines(run, config, last or (run.metrics() or [{}])[-1]):
        print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
