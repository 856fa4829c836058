"""The offline half of the paper's grid (``paper_experiment.py``): per mode and dataset size, collect a
noisy expert's rollouts once, relabel them with HEIR and with HIPSS, and train offline on each dataset
per seed."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from grid_cells import POLICIES, final_evaluation, kept_finished, resolved_offline_config, run_cell
from lanro.collect.cli import main as collect
from lanro.datasets.errors import DatasetError
from lanro.datasets.reader import LanroDataset
from lanro.hipss.checkpoint import CheckpointError, load_checkpoint
from lanro.relabel.cli import main as relabel
from results_files import keep

OFFLINE_DATASETS = {"raw": "lcsac", "heir": "heir", "hipss": "hipss"}  # offline, the method is the dataset
# The study's learner, which the grid keeps as its default so that its kept cells stay comparable: the
# paper's replay strategy (future, k = 2) and behaviour cloning of every transition at 2.5, lanro-relabel's
# and lanro-train --offline's defaults before the approach-cloning learner replaced them (final, k = 50,
# achieving transitions at 100; docs/results.md#cloning-the-approach). The grid passes every one of them
# to the commands explicitly, and names datasets by how they differ from the study's.
STUDY_K = 2
STUDY_STRATEGY = "future"
STUDY_BC_ON = "all"
STUDY_BC_WEIGHT = 2.5
WRONG_OBJECT_PROB = 0.5  # the noisy expert aims at a wrong object in half of its collected episodes
GATE_NOT_PASSED = 3  # lanro-relabel's exit code when the HIPSS model stays below its gate


def is_dataset(path: Path) -> bool:
    """Whether ``path`` holds a complete, valid dataset (one interrupted while written does not)."""
    try:
        LanroDataset(path)
        return True
    except DatasetError:
        return False


def dataset(path: Path, command: list[str]) -> Path | None:
    """Create a dataset with ``command`` unless a valid one is already there; None when HIPSS did not
    pass its gate (too few successful episodes to learn from)."""
    if is_dataset(path):
        return path
    if command[0] == "collect":
        code = collect([*command[1:], "--out", str(path), "--overwrite"])
    else:
        code = relabel([*command[1:], "--out", str(path), "--overwrite"])
    if code == GATE_NOT_PASSED:
        return None
    if code != 0:
        raise SystemExit(f"creating {path} failed with exit code {code}")
    return path


def offline_dataset_name(args: argparse.Namespace, mode: str, episodes: int, name: str) -> str:
    """The directory name of one of a mode's datasets: ``default-1000-raw``, ``default-1000-heir``,
    with ``-w0.9`` when the noisy expert aims at a wrong object in another share of its episodes than
    half, and after a relabelled one's name ``-final`` (``-episode``) when ``--strategy`` is not
    the study's (``future``), ``-k16`` when ``--k`` is not (2),
    ``-held`` under the held reward rule, and after a HIPSS one's ``-model0.5`` when its model was
    trained on the dataset of another share (``--hipss-model-share``). Datasets (and the cells trained
    on them) are told apart by these names alone."""
    share = f"-w{args.wrong_object_prob:g}" if args.wrong_object_prob != WRONG_OBJECT_PROB else ""
    if name == "raw":
        return f"{mode}-{episodes}-raw{share}"
    strategy = f"-{args.strategy}" if args.strategy != STUDY_STRATEGY else ""
    k = f"-k{args.k}" if args.k != STUDY_K else ""
    rule = "-held" if args.relabel_reward == "held" else ""
    lender = borrowed_share(args)
    model = f"-model{lender:g}" if name == "hipss" and lender is not None else ""
    return f"{mode}-{episodes}-{name}{share}{strategy}{k}{rule}{model}"


def borrowed_share(args: argparse.Namespace) -> float | None:
    """The wrong-object share of the dataset whose HIPSS model relabels the study's HIPSS dataset, where
    that is not the study's own dataset (``--hipss-model-share``); None where the study trains its
    own."""
    share = args.hipss_model_share
    return None if share is None or share == args.wrong_object_prob else share


def hipss_model(args: argparse.Namespace, mode: str, episodes: int) -> Path | None:
    """The HIPSS model trained on the mode's dataset of this size at the wrong-object share
    ``--hipss-model-share``, trained (with that dataset collected and relabelled) where it is not there
    yet; None when it did not pass its gate. A dataset with few successes gives its own model too few
    episodes to learn from; one collected with more of them teaches a model that labels it."""
    lender = argparse.Namespace(
        **{**vars(args), "wrong_object_prob": borrowed_share(args), "hipss_model_share": None}
    )
    model = trained_model_path(lender, offline_dataset_name(lender, mode, episodes, "raw"))
    if not is_hipss_model(model):
        relabelled = offline_datasets(lender, mode, episodes, {"hipss"})["hipss"]
        if relabelled is None:
            return None
        if not is_hipss_model(model):  # the dataset was there, its model not
            raise SystemExit(
                f"{relabelled} was relabelled with a HIPSS model that is not in {model}: remove the "
                "dataset to train the model again"
            )
    return model


def trained_model_path(args: argparse.Namespace, raw_name: str) -> Path:
    """Where the grid keeps the HIPSS model it trains on the raw dataset ``raw_name``: named after that
    dataset, as lanro-relabel names its own (``runs/hipss-<input name>``)."""
    return args.out / "models" / f"hipss-{raw_name}"


def is_hipss_model(path: Path) -> bool:
    """Whether ``path`` holds a complete HIPSS model."""
    try:
        load_checkpoint(path)
        return True
    except CheckpointError:
        return False


def offline_datasets(
    args: argparse.Namespace, mode: str, episodes: int, needed: set[str]
) -> dict[str, Path | None]:
    """One mode's datasets of one size, those ``needed`` of: the noisy expert's rollouts (every expert
    signal recorded), and the same relabelled with HEIR and with HIPSS (``--k`` transitions per
    episode; the HIPSS model trained on this dataset, or with ``--hipss-model-share`` on another share's;
    None when the HIPSS model did not pass its gate)."""
    data = args.out / "data"
    raw = dataset(
        data / offline_dataset_name(args, mode, episodes, "raw"),
        [
            "collect",
            "--mode",
            mode,
            "--episodes",
            str(episodes),
            "--policy",
            "noisy-expert",
            "--wrong-object-prob",
            str(args.wrong_object_prob),
            "--hindsight",
            "--seed",
            "0",
            "--workers",
            str(args.workers),
        ],
    )
    relabel = ["relabel", "--in", str(raw), "--strategy", args.strategy, "--k", str(args.k)]
    relabel += ["--relabel-reward", args.relabel_reward]
    found: dict[str, Path | None] = {"raw": raw}
    if "heir" in needed:
        found["heir"] = dataset(
            data / offline_dataset_name(args, mode, episodes, "heir"), [*relabel, "--with", "heir"]
        )
    if "hipss" in needed:
        hipss = data / offline_dataset_name(args, mode, episodes, "hipss")
        if borrowed_share(args) is None:  # the model learns from this dataset, named after it
            model = trained_model_path(args, raw.name)
            found["hipss"] = dataset(
                hipss, [*relabel, "--with", "hipss", "--save-model", str(model), "--overwrite"]
            )
        elif is_dataset(hipss):
            found["hipss"] = hipss
        else:
            model = hipss_model(args, mode, episodes)
            found["hipss"] = (
                None
                if model is None
                else dataset(hipss, [*relabel, "--with", "hipss", "--model", str(model)])
            )
    return found


def offline_cell(args: argparse.Namespace, dataset_path: Path, seed: int, relabelled: bool) -> list[str]:
    """The ``lanro-train`` options of one offline cell (without ``--out``): three evaluations; on a
    ``relabelled`` dataset with ``--relabel-ratio``, that share of every batch is relabelled; the
    cloning options always given, so that the cell does not follow lanro-train's defaults."""
    share = ["--relabel-ratio", str(args.relabel_ratio)] if relabelled and args.relabel_ratio else []
    cloning = ["--bc-normalise"] if args.bc_normalise else []
    cloning += ["--bc-on", args.bc_on, "--bc-weight", f"{args.bc_weight:g}"]
    return [
        "--offline",
        "--dataset",
        str(dataset_path),
        "--steps",
        str(args.offline_steps),
        "--seed",
        str(seed),
        "--eval-every",
        str(max(1, args.offline_steps // 3)),
        "--eval-episodes",
        str(args.eval_episodes),
        *share,
        *cloning,
    ]


def offline_settings(args: argparse.Namespace, mode: str, episodes: int, name: str, seed: int) -> dict:
    """The settings an offline cell is kept (and resumed) under (see :func:`kept_finished`): its
    dataset's name (which holds the dataset's settings), the scratch dataset's fingerprint where it
    exists, and the whole config ``lanro-train`` resolves the cell's command to, so that a changed
    offline default runs the cell again instead of reusing it."""
    dataset_name = offline_dataset_name(args, mode, episodes, name)
    path = args.out / "data" / dataset_name
    cell = offline_cell(args, path, seed, relabelled=name != "raw")
    # where the scratch dataset exists, its content too: a run on another collection of the same name is
    # not passed off as trained on this one
    fingerprint = LanroDataset(path).fingerprint if is_dataset(path) else None
    return {
        "dataset": dataset_name,
        "dataset_fingerprint": fingerprint,
        "offline_config": resolved_offline_config(cell, mode),
    }


def evaluated(args: argparse.Namespace, kept_to: Path) -> bool:
    """Whether the kept cell holds the evaluations ``--offline-final-episodes`` asks for (of its last
    policy and of its best evaluation's, each on that many episodes)."""
    episodes = args.offline_final_episodes
    return not episodes or all((kept_to / f"eval-{which}-{episodes}.json").is_file() for which in POLICIES)


def offline_grid(args: argparse.Namespace) -> list[Path]:
    """Per mode and dataset size: collect once, relabel with HEIR and HIPSS, train offline on each
    (per seed); with ``--offline-final-episodes``, evaluate each cell's last and best policies."""
    runs = []
    for mode in args.modes:
        for episodes in args.episodes:
            names = [name for name, method in OFFLINE_DATASETS.items() if method in args.methods]
            todo = []
            for name, seed in ((name, seed) for name in names for seed in args.seeds):
                kept_to = args.results / "offline" / f"{mode}-{episodes}-{name}-{seed}"
                settings = offline_settings(args, mode, episodes, name, seed)
                if kept_finished(kept_to, args.offline_steps, "updates", settings) and evaluated(
                    args, kept_to
                ):
                    print(f"offline {mode:<10} {episodes:>5} {name:<6} seed {seed}: kept in {kept_to}")
                    runs.append(kept_to)
                else:
                    todo.append((name, seed, kept_to))
            if not todo:
                continue  # every cell kept: the datasets are not needed
            datasets = offline_datasets(args, mode, episodes, {name for name, *_ in todo})
            if "hipss" in datasets and datasets["hipss"] is None:
                print(f"offline {mode:<10} {episodes} hipss: the HIPSS model did not pass its gate; no cells")
            for name, seed, kept_to in todo:  # each cell resumed under its own settings
                path = datasets[name]
                if path is None:
                    continue
                settings = offline_settings(args, mode, episodes, name, seed)  # the dataset exists now
                out = args.out / "offline" / kept_to.name
                started = time.perf_counter()
                cell = offline_cell(args, path, seed, relabelled=name != "raw")
                status = run_cell(out, cell, args.offline_steps, "updates", settings)
                keep(out, kept_to)
                for which in POLICIES if args.offline_final_episodes else ():
                    final_evaluation(out, kept_to, args.offline_final_episodes, which)
                print(
                    f"offline {mode:<10} {episodes:>5} {name:<6} seed {seed}: {status} "
                    f"({time.perf_counter() - started:.0f} s)"
                )
                runs.append(out)
    return runs
