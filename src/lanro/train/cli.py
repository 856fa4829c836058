"""``lanro-train``: language-conditioned SAC, offline from datasets or online in the environment."""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time

from lanro.cluster import BACKENDS
from lanro.datasets.cli import data_root, resolve
from lanro.datasets.errors import DatasetError
from lanro.progress import progress_bar
from lanro.relabel.hipss.checkpoint import CheckpointError
from lanro.train.agent import SacConfig
from lanro.train.checkpoint import AgentCheckpointError
from lanro.train.offline import OfflineConfig, train_offline
from lanro.train.online import HINDSIGHT_MODES, OnlineConfig, train_online
from lanro.train.run_dir import RunDirectory, RunError

PROG = "lanro-train"
# The paper's settings (SPEC §4): 16 workers, one critic, 1 M replay, epochs per mode.
PAPER_EPOCHS = {"default": 20, "color": 30, "shape": 30, "colorshape": 50}


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``lanro-train``."""
    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Train language-conditioned SAC (LCSAC) offline on datasets or online in the LANRO "
        "environment, with optional hindsight relabelling (HEIR, HIPSS). A run directory gets the resolved "
        "config, metrics.jsonl and checkpoints; --resume continues it.",
        epilog="examples:\n"
        "  lanro-train --online --mode colorshape --hindsight hipss --seed 1 --out runs/cs-hipss-1\n"
        "  lanro-train --online --mode default --prefill data/def-noisy --out runs/def-lcsac\n"
        "  lanro-train --offline --dataset data/cs-heir --steps 200000 --out runs/cs-heir-offline\n"
        "  lanro-train --resume runs/cs-hipss-1",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    kind = parser.add_mutually_exclusive_group(required=True)
    kind.add_argument("--online", action="store_true", help="train in the environment with rollout workers")
    kind.add_argument("--offline", action="store_true", help="train from datasets only")
    kind.add_argument("--resume", metavar="RUN", help="continue the run in this directory")
    parser.add_argument("--out", help="run directory to create (default runs/<mode>-<hindsight>-<seed>)")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing run directory")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, help="torch threads (default: 1 online, 2 offline)")
    parser.add_argument("--tensorboard", action="store_true", help="also write TensorBoard event files")
    parser.add_argument("--root", help="data root for dataset names (default $LANRO_DATA_ROOT or ./data)")
    sac = parser.add_argument_group("LCSAC (SPEC §4)")
    sac.add_argument("--preset", choices=["paper"], help="the paper's hyperparameters (see README)")
    sac.add_argument("--batch-size", type=int, default=1024)
    sac.add_argument("--gamma", type=float, default=0.98)
    sac.add_argument("--lr", type=float, default=1e-3, help="actor, critic and temperature learning rate")
    sac.add_argument("--alpha", type=float, help="fixed temperature (default: auto-tuned)")
    sac.add_argument("--single-critic", action="store_true", help="one critic, as the paper (default: two)")
    sac.add_argument("--one-hot", action="store_true", help="one-hot words instead of learned embeddings")
    sac.add_argument(
        "--bc-weight", type=float, help="behaviour-cloning weight (offline default 2.5, online 0)"
    )
    online = parser.add_argument_group("online")
    online.add_argument("--mode", default="default", help="instruction mode")
    online.add_argument("--num-objects", type=int, default=2)
    online.add_argument("--hindsight", choices=HINDSIGHT_MODES, default="none")
    online.add_argument(
        "--hindsight-prob", type=float, default=0.25, help="expert-signal gating (paper 0.25)"
    )
    online.add_argument("--workers", type=int, default=2, help="rollout worker processes (or Ray actors)")
    online.add_argument(
        "--backend",
        choices=BACKENDS,
        help="rollout workers as local processes (default) or Ray actors, learner here",
    )
    online.add_argument(
        "--address", help="with --backend ray: the cluster (auto, ray://host:port; default: local instance)"
    )
    online.add_argument("--epochs", type=int, help="epochs (default 20; with --resume: extend to this many)")
    online.add_argument("--cycles", type=int, default=50, help="cycles per epoch")
    online.add_argument("--episodes-per-worker", type=int, default=2, help="episodes per worker per cycle")
    online.add_argument("--updates-per-cycle", type=int, default=30)
    online.add_argument("--eval-episodes", type=int, default=20)
    online.add_argument("--replay-size", type=int, default=1_000_000)
    online.add_argument("--strategy", default="future", help="HEIR/HIPSS replay strategy")
    online.add_argument(
        "--relabel-ratio", type=float, help="share of relabelled transitions per batch (0.25)"
    )
    online.add_argument("--hipss-gate", type=float, default=0.7)
    online.add_argument("--prefill", action="append", default=[], help="dataset to start the replay with")
    online.add_argument("--record", help="also save the run's training episodes as a dataset here")
    offline = parser.add_argument_group("offline")
    offline.add_argument("--dataset", action="append", default=[], help="dataset to learn from (repeatable)")
    offline.add_argument("--steps", type=int, default=20_000, help="gradient updates")
    offline.add_argument("--eval-every", type=int, default=2_000, help="updates between evaluations")
    return parser


def sac_config(args: argparse.Namespace, offline: bool) -> SacConfig:
    """The SAC settings from the command line."""
    bc = args.bc_weight if args.bc_weight is not None else (2.5 if offline else 0.0)
    config = SacConfig(
        gamma=args.gamma,
        actor_lr=args.lr,
        critic_lr=args.lr,
        alpha_lr=args.lr,
        batch_size=args.batch_size,
        alpha=args.alpha,
        twin_critics=not args.single_critic,
        one_hot=args.one_hot,
        bc_weight=bc,
    )
    if args.preset == "paper":
        config = dataclasses.replace(config, twin_critics=False, clip_target=False)
    return config


def run_offline(args: argparse.Namespace, run: RunDirectory, config: OfflineConfig, resume: bool) -> dict:
    """Offline training with a progress bar."""
    start = run.progress()["updates"] if resume and run.has_checkpoint() else 0
    bar = progress_bar(config.steps, "upd", "train offline")
    bar.update(start)

    def on_update(update: int, row: dict | None) -> None:
        bar.update(1)
        if row is not None:
            bar.set_postfix(eval_success=f"{row['eval_success']:.2f}", refresh=False)

    try:
        return train_offline(config, run, resume=resume, on_update=on_update)
    finally:
        bar.close()


def run_online(args: argparse.Namespace, run: RunDirectory, config: OnlineConfig, resume: bool) -> dict:
    """Online training with a progress bar over environment steps."""
    per_epoch = config.cycles * max(config.workers, 1) * config.episodes_per_worker * 50
    bar = progress_bar(config.epochs * per_epoch, "step", f"train online {config.mode}")
    state_seen = {"steps": run.progress()["env_steps"] if resume and run.has_checkpoint() else 0}
    bar.update(state_seen["steps"])
    latest = {"eval": "-", "clock": time.perf_counter(), "updates": None}

    def on_cycle(state, row: dict | None) -> None:
        bar.update(state.env_steps - state_seen["steps"])
        state_seen["steps"] = state.env_steps
        if row is not None:
            latest["eval"] = f"{row['eval_success']:.2f}"
        now = time.perf_counter()
        if latest["updates"] is None:
            latest["updates"] = state.agent.updates
        rate = (state.agent.updates - latest["updates"]) / max(now - latest["clock"], 1e-9)
        bar.set_postfix(
            updates=state.agent.updates,
            updates_per_s=f"{rate:.1f}",
            eval_success=latest["eval"],
            refresh=False,
        )

    try:
        return train_online(config, run, resume=resume, on_cycle=on_cycle)
    finally:
        bar.close()


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``lanro-train``."""
    args = build_parser().parse_args(argv)
    run: RunDirectory | None = None
    try:
        if args.resume:
            run = RunDirectory.open(args.resume)
            saved = run.config
            if saved["trainer"] == "offline":
                config = OfflineConfig.from_dict(saved)
            else:
                config = OnlineConfig.from_dict(saved)
                changes = {}
                if args.epochs is not None and args.epochs != config.epochs:
                    changes["epochs"] = args.epochs
                if args.backend is not None:  # where the workers run does not change the results
                    changes.update(backend=args.backend, address=args.address)
                if changes:
                    config = dataclasses.replace(config, **changes)
                    run.save_config(config.as_dict())
            resume = True
        else:
            root = data_root(args.root)
            threads = args.threads
            if args.offline:
                if not args.dataset:
                    raise ValueError("--offline needs at least one --dataset")
                config = OfflineConfig(
                    datasets=tuple(str(resolve(d, root)) for d in args.dataset),
                    steps=args.steps,
                    eval_every=args.eval_every,
                    eval_episodes=args.eval_episodes,
                    seed=args.seed,
                    threads=threads or 2,
                    relabel_ratio=args.relabel_ratio,
                    sac=sac_config(args, offline=True),
                )
                out = args.out or f"runs/offline-{os.path.basename(config.datasets[0])}-{args.seed}"
            else:
                epochs = args.epochs or (PAPER_EPOCHS.get(args.mode.lower(), 20) if args.preset else 20)
                workers = 16 if args.preset == "paper" and args.workers == 2 else args.workers
                config = OnlineConfig(
                    mode=args.mode,
                    num_objects=args.num_objects,
                    hindsight=args.hindsight,
                    hindsight_prob=args.hindsight_prob,
                    workers=workers,
                    epochs=epochs,
                    cycles=args.cycles,
                    episodes_per_worker=args.episodes_per_worker,
                    updates_per_cycle=args.updates_per_cycle,
                    eval_episodes=args.eval_episodes,
                    replay_size=args.replay_size,
                    strategy=args.strategy,
                    relabel_ratio=args.relabel_ratio if args.relabel_ratio is not None else 0.25,
                    hipss_gate=args.hipss_gate,
                    prefill=tuple(str(resolve(d, root)) for d in args.prefill),
                    record=args.record,
                    seed=args.seed,
                    threads=threads or 1,
                    backend=args.backend or "local",
                    address=args.address,
                    sac=sac_config(args, offline=False),
                )
                out = args.out or f"runs/{config.mode}-{config.hindsight}-{args.seed}"
            run = RunDirectory.create(out, config.as_dict(), overwrite=args.overwrite)
            resume = False
        if args.tensorboard:
            run.enable_tensorboard()
        if isinstance(config, OfflineConfig):
            last = run_offline(args, run, config, resume)
        else:
            last = run_online(args, run, config, resume)
    except (DatasetError, RunError, CheckpointError, AgentCheckpointError) as error:
        print(f"{PROG}: error: {error}", file=sys.stderr)
        return 1
    except ValueError as error:  # a bad argument value
        print(f"{PROG}: error: {error}", file=sys.stderr)
        return 2
    except RuntimeError as error:  # workers or the Ray cluster lost; the last checkpoint is intact
        print(f"{PROG}: error: {error}", file=sys.stderr)
        if run is not None:
            print(f"{PROG}: continue with: lanro-train --resume {run.path}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        where = f"; continue with: lanro-train --resume {run.path}" if run is not None else ""
        print(f"{PROG}: interrupted{where}", file=sys.stderr)
        return 130
    interval = last.get("eval_success_ci95")
    spread = f" (95 % interval {interval[0]:.2f}-{interval[1]:.2f})" if interval else ""
    print(
        f"run {run.path}: eval success {last.get('eval_success', float('nan')):.2f}{spread} after "
        f"{last.get('updates', 0)} updates and {last.get('env_steps', 0)} env steps; "
        f"checkpoint {run.agent_path}, metrics {run.path / 'metrics.jsonl'}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
