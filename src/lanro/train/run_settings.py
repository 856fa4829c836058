"""The configuration of a new ``lanro-train`` run from its command line: the preset's settings with
the options the user gave in their place, its input datasets read and verified, and its memory
checked against the machine's, before anything is written."""

from __future__ import annotations

import argparse
import dataclasses
import os
from pathlib import Path

from lanro.agent.lcsac import SacConfig
from lanro.commands import (
    UserError,
)
from lanro.datasets.paths import data_root, dataset_output, resolve
from lanro.datasets.provenance import check_disjoint
from lanro.datasets.reader import LanroDataset
from lanro.env.language import INSTRUCTION_LENGTH
from lanro.env.layout import ObservationLayout
from lanro.env.modes import Mode
from lanro.env.robot import ACTION_SIZE
from lanro.train.arguments import critic_count
from lanro.train.config import (
    OFFLINE_BC_ON,
    OFFLINE_BC_WEIGHT,
    ONLINE_RELABEL_RATIO,
    ONLINE_TARGET_ENTROPY,
    OfflineConfig,
    OnlineConfig,
    preset_loop,
)
from lanro.train.dataset_source import check_trainable_together
from lanro.train.memory import check_fits, replay_bytes, update_bytes
from lanro.train.online import check_prefill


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
    loop = {  # the preset's loop, each setting the user gave in its place
        name: getattr(args, name) if getattr(args, name) is not None else value
        for name, value in preset_loop(args.preset, args.mode).items()
    }
    paths = [resolve(d, root) for d in args.prefill]
    refuse_twice(paths, "--prefill")
    config = OnlineConfig(
        mode=args.mode,
        num_objects=args.num_objects,
        hindsight=args.hindsight,
        hindsight_prob=args.hindsight_prob,
        **loop,
        eval_episodes=args.eval_episodes,
        replay_size=args.replay_size,
        strategy=args.strategy,
        k=args.k,
        n_step=args.n_step,
        relabel_share=args.relabel_share,
        relabel_reward=args.relabel_reward,
        relabel_ratio=args.relabel_ratio if args.relabel_ratio is not None else ONLINE_RELABEL_RATIO,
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
