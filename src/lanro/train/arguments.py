"""``lanro-train``'s command line: the parser, and the options that apply to each kind of run."""

from __future__ import annotations

import argparse

from lanro.agent.lcsac import BC_ON
from lanro.commands import (
    LanroArgumentParser,
    UserError,
    finite_float,
    float_in,
    int_at_least,
    int_in,
    non_negative_float,
    positive_float,
    positive_int,
    probability,
    refuse_options,
    seed_value,
)
from lanro.devices import add_device_argument
from lanro.env.modes import Mode
from lanro.env.reach import MAX_OBJECTS
from lanro.hindsight.relabelling import PAPER_K, PAPER_STRATEGY, Strategy
from lanro.hipss.metrics import MEANING_GATE
from lanro.runtime.cluster import BACKENDS, address_value
from lanro.train.config import (
    DEFAULT_WORKERS,
    HINDSIGHT_MODES,
    OFFLINE_BC_WEIGHT,
    PRESETS,
    OfflineConfig,
)
from lanro.train.console import PROG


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
        help="torch threads (default 1: a second thread slows the learner down badly when the other core "
        "is busy; docs/benchmarks.md)",
    )
    add_device_argument(parser, "the learner and HIPSS (rollouts run on the CPU)")
    parser.add_argument("--tensorboard", action="store_true", help="also write TensorBoard event files")
    parser.add_argument(
        "--eval-episodes", type=positive_int, default=20, help="episodes per evaluation, online and offline"
    )
    parser.add_argument("--root", help="data root for dataset names (default $LANRO_DATA_ROOT or ./data)")
    sac = parser.add_argument_group("LCSAC (docs/training.md)")
    sac.add_argument("--preset", choices=PRESETS, help="the paper's hyperparameters (docs/training.md)")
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
        help=f"rollout worker processes (or Ray actors; default {DEFAULT_WORKERS}, --preset paper: 16); 0 "
        "rolls out in this process, between updates",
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
        default=MEANING_GATE,
        help="held-out meaning accuracy HIPSS must reach before its labels are used",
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
