"""``lanro-train``: language-conditioned SAC, offline from datasets or online in the environment."""

from __future__ import annotations

import argparse
import dataclasses
import shutil
from pathlib import Path

from lanro import locking
from lanro.agent.checkpoint import AgentCheckpointError
from lanro.commands import (
    UserError,
    given_options,
    run_command,
)
from lanro.datasets.errors import DatasetError
from lanro.datasets.reader import LanroDataset
from lanro.datasets.writer import check_new_dataset
from lanro.hipss.checkpoint import CheckpointError
from lanro.ownership import check_own_place, check_separate
from lanro.runtime.cluster import ClusterError
from lanro.runtime.run_dir import RunDirectory, RunError
from lanro.train.arguments import build_parser, check_options
from lanro.train.config import (
    OfflineConfig,
    OnlineConfig,
)
from lanro.train.console import PROG, closing_lines, finished, resume_point, run_offline, run_online
from lanro.train.run_settings import check_memory, new_config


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
