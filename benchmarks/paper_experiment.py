"""The paper's experiment as one command: modes x methods x seeds, online, then the same comparison
offline (collect once, relabel with HEIR and HIPSS, train on raw vs HEIR vs HIPSS datasets).

    .venv/bin/python benchmarks/paper_experiment.py --budget 20000 --seeds 0 1 --out paper-runs
    .venv/bin/python benchmarks/paper_experiment.py --modes default colorshape --methods lcsac hipss
    .venv/bin/python benchmarks/paper_experiment.py --preset small --out paper-runs-small
    .venv/bin/python benchmarks/paper_experiment.py --preset quarter --modes default --seeds 0 1 2

``--budget`` is the number of true env steps per online cell (rounded to whole epochs of ``--cycles``
cycles x workers x ``--episodes-per-worker`` episodes x 50 steps); ``--preset quarter`` gives each mode
a quarter of the paper's budget in the loop the ablations found (docs/results.md), and keeps its cells
in ``docs/results/quarter/``; the paper used 1.6 M (Default), 2.4 M (Color, Shape) and
4.0 M (ColorShape) with 16 workers. Finished cells are skipped and interrupted ones resumed, so the
command can be rerun after a stop. At the end it prints the markdown tables and writes
``<out>/online.png`` and ``<out>/offline.png``. Every finished cell's ``config.json`` and
``metrics.jsonl`` are also kept in ``docs/results/paper/`` (``--results`` elsewhere), and

    .venv/bin/python benchmarks/paper_experiment.py --report  # or --preset quarter --report

prints the tables and writes the figures from those files alone, so they regenerate from the
repository.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from lanro.collect.cli import main as collect
from lanro.commands import given_options
from lanro.datasets.errors import DatasetError
from lanro.datasets.reader import LanroDataset
from lanro.eval.cli import main as evaluate
from lanro.eval.compare import METHOD_NAMES, group, load_curve, markdown_table, plot, t_half_width_95
from lanro.hipss.checkpoint import CheckpointError, load_checkpoint
from lanro.relabel.cli import main as relabel
from lanro.train.cli import build_parser, check_options, new_config, offline_config
from lanro.train.cli import main as train
from lanro.train.offline import OFFLINE_BC_WEIGHT, OfflineConfig
from lanro.train.online import OnlineConfig
from results_files import RESULTS, keep, kept

METHODS = {"lcsac": "none", "heir": "heir", "hipss": "hipss"}
OFFLINE_DATASETS = {"raw": "lcsac", "heir": "heir", "hipss": "hipss"}  # offline, the method is the dataset
DEFAULT_K = 2  # lanro-relabel's transitions per relabelled episode
MODES = ("default", "color", "shape", "colorshape")
STEPS_PER_EPISODE = 50
DEFAULT_BUDGET = 20_000
WRONG_OBJECT_PROB = 0.5  # the noisy expert aims at a wrong object in half of its collected episodes
GATE_NOT_PASSED = 3  # lanro-relabel's exit code when the HIPSS model stays below its gate
# --preset small: every mode, one seed, in under 30 minutes on 2 cores (docs/results.md)
SMALL = {"budget": 5_000, "cycles": 25, "episodes": [500], "offline_steps": 1_500, "eval_episodes": 20}
# --preset quarter: a quarter of the paper's true env steps per mode, with the sample-efficient loop
# found by the ablations (docs/results.md): 16 episodes per worker per cycle, 4x the paper's updates
QUARTER_BUDGETS = {"default": 400_000, "color": 600_000, "shape": 600_000, "colorshape": 1_000_000}
# (lanro-train's defaults; given explicitly, so that the cells do not change with them)
QUARTER = {
    "cycles": 25,
    "episodes_per_worker": 16,
    "updates_per_cycle": 120,
    "eval_episodes": 50,
    "final_episodes": 200,
    # the offline study: datasets of two sizes from a noisy expert that aims at a wrong object in half
    # of its episodes, 3,000 updates per cell
    "episodes": [250, 1000],
    "wrong_object_prob": WRONG_OBJECT_PROB,
    "offline_steps": 3_000,
    "relabel_ratio": 0.25,
    "relabel_reward": "held",  # lanro-relabel's default: the paper's rule made relabelled data harmful
}


def last_metrics(run: Path) -> dict | None:
    """The run's last metrics row (None before its first evaluation)."""
    path = run / "metrics.jsonl"
    if not path.is_file():
        return None
    rows = [line for line in path.read_text().splitlines() if line.strip()]
    return json.loads(rows[-1]) if rows else None


def finished(run: Path, epochs_or_steps: int, key: str) -> bool:
    """Whether the run's last metrics row reached the target."""
    last = last_metrics(run)
    return last is not None and last.get(key, 0) >= epochs_or_steps


def run_cell(out: Path, args: list[str], target: int, key: str, settings: dict) -> str:
    """Start, resume or skip one training run: a run already in ``out`` is skipped (finished) or
    resumed only when it was started with these ``settings``; otherwise it is started over, so a scratch
    folder shared by two variants of the study never passes one off as the other."""
    if kept_finished(out, target, key, settings):
        return "done before"
    if (out / "checkpoints" / "latest" / "progress.json").is_file() and same_settings(out, settings):
        code = train(["--resume", str(out)])
        status = "resumed"
    else:
        code = train([*args, "--out", str(out), "--overwrite"])
        status = "ran"
    if code != 0:
        raise SystemExit(f"training {out} failed with exit code {code}")
    return status


def kept_finished(kept_to: Path, target: int, key: str, settings: dict) -> bool:
    """Whether the repository already keeps this cell finished (``docs/results``), trained with these
    ``settings`` (config.json fields, ``sac.bc_weight`` for a nested one; ``dataset``: the name of its
    one dataset; ``online_config`` / ``offline_config``: the whole config a cell's command resolves to,
    an offline one without its datasets' paths, so that a changed default of ``lanro-train`` runs the
    cell again instead of reusing it). Then the grid reuses
    it, so a rerun in a fresh checkout (the scratch runs gone) only runs the cells that are missing."""
    return finished(kept_to, target, key) and same_settings(kept_to, settings)


def same_settings(run: Path, settings: dict) -> bool:
    """Whether the run in ``run`` was started with ``settings`` (see :func:`kept_finished`)."""
    try:
        config = json.loads((run / "config.json").read_text())
    except (OSError, ValueError):
        return False
    expected = dict(settings)
    dataset_name = expected.pop("dataset", None)  # offline: the dataset's name, which holds its settings
    if dataset_name is not None and [Path(p).name for p in config.get("datasets", [])] != [dataset_name]:
        return False
    for key, kind in (("online_config", OnlineConfig), ("offline_config", OfflineConfig)):
        whole = expected.pop(key, None)
        if whole is None:
            continue
        try:  # read as lanro-train reads it, so a config written before a field was added still compares
            kept_config = kind.from_dict(config).as_dict()
        except (KeyError, TypeError, ValueError):
            return False
        if kind is OfflineConfig:
            kept_config.pop("datasets")  # the scratch and kept paths differ: compared by name above
        if kept_config != whole:
            return False
    return all(config_value(config, name) == value for name, value in expected.items())


def config_value(config: dict, name: str) -> object:
    """The field ``name`` of a run's config, ``a.b`` naming field ``b`` of the section ``a``."""
    for part in name.split("."):
        config = config.get(part) if isinstance(config, dict) else None
    return config


def online_epochs(args: argparse.Namespace, mode: str) -> int:
    """Epochs of an online cell in ``mode``: its budget (``--budget``, or a quarter of the paper's with
    ``--preset quarter``) in whole epochs."""
    per_epoch = args.cycles * args.workers * args.episodes_per_worker * STEPS_PER_EPISODE
    budget = QUARTER_BUDGETS[mode] if args.preset == "quarter" and args.budget is None else args.budget
    return max(1, round((budget or DEFAULT_BUDGET) / per_epoch))


def online_cell(args: argparse.Namespace, mode: str, method: str, seed: int) -> list[str]:
    """The ``lanro-train`` options of one online cell."""
    return [
        "--online",
        "--mode",
        mode,
        "--hindsight",
        METHODS[method],
        "--seed",
        str(seed),
        "--epochs",
        str(online_epochs(args, mode)),
        "--cycles",
        str(args.cycles),
        "--workers",
        str(args.workers),
        "--episodes-per-worker",
        str(args.episodes_per_worker),
        "--updates-per-cycle",
        str(args.updates_per_cycle),
        *(["--relabel-share", "fixed"] if METHODS[method] != "none" else []),
        "--eval-episodes",
        str(args.eval_episodes),
    ]


def train_options(argv: list[str]) -> argparse.Namespace:
    """``lanro-train argv``'s options, parsed and checked as the command checks them."""
    parser = build_parser()
    options = parser.parse_args(argv)
    check_options(options, given_options(parser, argv))
    return options


def resolved_online_config(argv: list[str]) -> dict:
    """The config ``lanro-train argv`` writes for an online run (every default applied), as a dict."""
    return new_config(train_options(argv))[0].as_dict()


def resolved_offline_config(argv: list[str], mode: str) -> dict:
    """The config ``lanro-train argv`` writes for an offline run on datasets of ``mode`` (every default
    applied; the datasets need not exist yet), as a dict without the datasets' paths."""
    options = train_options(argv)
    config = offline_config(options, [Path(path) for path in options.dataset], mode).as_dict()
    config.pop("datasets")
    return config


def online_grid(args: argparse.Namespace) -> list[Path]:
    """Every (mode, method, seed) online cell."""
    runs = []
    for mode in args.modes:
        epochs = online_epochs(args, mode)
        for method in args.methods:
            for seed in args.seeds:
                out = args.out / "online" / f"{mode}-{method}-{seed}"
                kept_to = args.results / "online" / out.name
                cell = online_cell(args, mode, method, seed)
                # the whole config holds mode, method, seed, epochs, loop and evaluation episodes
                settings = {"online_config": resolved_online_config(cell)}
                final = kept_to / f"eval-final-{args.final_episodes}.json"
                if kept_finished(kept_to, epochs, "epoch", settings) and (
                    not args.final_episodes or final.is_file()
                ):
                    print(f"online {mode:<10} {method:<6} seed {seed}: kept in {kept_to}")
                    runs.append(kept_to)
                    continue
                started = time.perf_counter()
                status = run_cell(out, cell, epochs, "epoch", settings)
                keep(out, kept_to)
                if args.final_episodes:
                    final_evaluation(out, kept_to, args.final_episodes)
                print(
                    f"online {mode:<10} {method:<6} seed {seed}: {status} "
                    f"({time.perf_counter() - started:.0f} s)"
                )
                runs.append(out)
    return runs


def final_evaluation(run: Path, kept_to: Path, episodes: int) -> dict:
    """The finished run's final policy on ``episodes`` evaluation episodes (``lanro-eval --policy``),
    kept beside its metrics as ``eval-final-<episodes>.json``; skipped when kept already."""
    target = kept_to / f"eval-final-{episodes}.json"
    if not target.is_file():
        out = run.parent / f"{run.name}-eval-final-{episodes}"  # never inside the run: an input
        command = ["--policy", str(run), "--episodes", str(episodes)]
        if evaluate([*command, "--out", str(out), "--overwrite"]) != 0:
            raise SystemExit(f"evaluating {run} failed")
        target.write_text((out / "summary.json").read_text())
    return json.loads(target.read_text())


def final_table(folder: Path) -> str:
    """Markdown: the final policies' success per mode and method, the mean over seeds with its 95 %
    interval (Student's t), and each seed's own (Wilson, over its evaluation episodes)."""
    cells: dict[tuple[str, str], list[tuple[int, dict]]] = {}
    for summary_path in sorted(folder.glob("*/eval-final-*.json")):
        config = json.loads((summary_path.parent / "config.json").read_text())
        method = METHOD_NAMES.get(config["hindsight"], config["hindsight"])
        summary = json.loads(summary_path.read_text())
        cells.setdefault((config["mode"], method), []).append((config["seed"], summary))
    lines = [
        "| mode | method | seeds | final policy: mean (95 % interval over seeds) | per seed (Wilson 95 %) |",
        "|---|---|---|---|---|",
    ]
    for (mode, method), runs in sorted(cells.items(), key=lambda item: (MODES.index(item[0][0]), item[0][1])):
        rates = np.array([summary["success_rate"] for _, summary in runs])
        mean = float(rates.mean())
        interval = ""
        if len(rates) > 1:
            half = float(t_half_width_95(rates))
            interval = f" ({max(0.0, mean - half):.2f}-{min(1.0, mean + half):.2f})"
        seeds = ", ".join(
            f"s{seed} {summary['success_rate']:.2f} ({summary['success_ci95'][0]:.2f}-"
            f"{summary['success_ci95'][1]:.2f}, {summary['episodes']} eps)"
            for seed, summary in sorted(runs, key=lambda run: run[0])
        )
        lines.append(f"| {mode} | {method} | {len(runs)} | {mean:.2f}{interval} | {seeds} |")
    return "\n".join(lines)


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
    half, and after a relabelled one's name ``-k16`` when ``--k`` is not lanro-relabel's default,
    ``-held`` under the held reward rule, and after a HIPSS one's ``-model0.5`` when its model was
    trained on the dataset of another share (``--hipss-model-share``). Datasets (and the cells trained
    on them) are told apart by these names alone."""
    share = f"-w{args.wrong_object_prob:g}" if args.wrong_object_prob != WRONG_OBJECT_PROB else ""
    if name == "raw":
        return f"{mode}-{episodes}-raw{share}"
    k = f"-k{args.k}" if args.k != DEFAULT_K else ""
    rule = "-held" if args.relabel_reward == "held" else ""
    lender = borrowed_share(args)
    model = f"-model{lender:g}" if name == "hipss" and lender is not None else ""
    return f"{mode}-{episodes}-{name}{share}{k}{rule}{model}"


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
    relabel = ["relabel", "--in", str(raw), "--k", str(args.k), "--relabel-reward", args.relabel_reward]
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
    ``relabelled`` dataset with ``--relabel-ratio``, that share of every batch is relabelled."""
    share = ["--relabel-ratio", str(args.relabel_ratio)] if relabelled and args.relabel_ratio else []
    cloning = ["--bc-normalise"] if args.bc_normalise else []
    if args.bc_weight is not None:
        cloning += ["--bc-weight", str(args.bc_weight)]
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
    dataset's name (which holds the dataset's settings) and the whole config ``lanro-train`` resolves
    the cell's command to, so that a changed offline default runs the cell again instead of reusing it."""
    dataset_name = offline_dataset_name(args, mode, episodes, name)
    cell = offline_cell(args, args.out / "data" / dataset_name, seed, relabelled=name != "raw")
    return {"dataset": dataset_name, "offline_config": resolved_offline_config(cell, mode)}


def offline_grid(args: argparse.Namespace) -> list[Path]:
    """Per mode and dataset size: collect once, relabel with HEIR and HIPSS, train offline on each
    (per seed)."""
    runs = []
    for mode in args.modes:
        for episodes in args.episodes:
            names = [name for name, method in OFFLINE_DATASETS.items() if method in args.methods]
            todo = []
            for name, seed in ((name, seed) for name in names for seed in args.seeds):
                kept_to = args.results / "offline" / f"{mode}-{episodes}-{name}-{seed}"
                settings = offline_settings(args, mode, episodes, name, seed)
                if kept_finished(kept_to, args.offline_steps, "updates", settings):
                    print(f"offline {mode:<10} {episodes:>5} {name:<6} seed {seed}: kept in {kept_to}")
                    runs.append(kept_to)
                else:
                    todo.append((name, seed, kept_to, settings))
            if not todo:
                continue  # every cell kept: the datasets are not needed
            datasets = offline_datasets(args, mode, episodes, {name for name, *_ in todo})
            if "hipss" in datasets and datasets["hipss"] is None:
                print(f"offline {mode:<10} {episodes} hipss: the HIPSS model did not pass its gate; no cells")
            for name, seed, kept_to, settings in todo:  # each cell resumed under its own settings
                path = datasets[name]
                if path is None:
                    continue
                out = args.out / "offline" / kept_to.name
                started = time.perf_counter()
                cell = offline_cell(args, path, seed, relabelled=name != "raw")
                status = run_cell(out, cell, args.offline_steps, "updates", settings)
                keep(out, kept_to)
                print(
                    f"offline {mode:<10} {episodes:>5} {name:<6} seed {seed}: {status} "
                    f"({time.perf_counter() - started:.0f} s)"
                )
                runs.append(out)
    return runs


def mean_interval(values: list[float], rate: bool = False) -> str:
    """'mean (low to high)': the mean and its 95 % Student-t interval, kept within 0 and 1 for a
    success ``rate`` (a difference of rates is not); the value alone for one, '-' for none."""
    if not values:
        return "-"
    mean = sum(values) / len(values)
    if len(values) == 1:
        return f"{mean:.2f}"
    half = float(t_half_width_95(np.array(values)))
    low, high = mean - half, mean + half
    if rate:
        low, high = max(0.0, low), min(1.0, high)
    return f"{mean:.2f} ({low:.2f} to {high:.2f})"


def offline_finals(folder: Path) -> dict[tuple[str, int, str], dict[int, float]]:
    """(mode, episodes, dataset) -> seed -> final success of the offline cells kept in ``folder``."""
    finals: dict[tuple[str, int, str], dict[int, float]] = {}
    for run in kept(folder):
        mode, episodes, name, seed = run.name.rsplit("-", 3)
        finals.setdefault((mode, int(episodes), name), {})[int(seed)] = last_metrics(run)["eval_success"]
    return finals


def offline_gains(folder: Path) -> str:
    """Markdown table of what relabelling gives offline: per mode and dataset size, each dataset's final
    success (mean over seeds, 95 % t interval) and the gain of HEIR and HIPSS over the raw dataset,
    paired by seed (the same seed trains on each dataset), with its interval."""
    finals: dict[tuple[str, int], dict[str, dict[int, float]]] = {}
    for (mode, episodes, name), by_seed in offline_finals(folder).items():
        finals.setdefault((mode, episodes), {})[name] = by_seed

    lines = [
        "| mode | episodes | seeds | raw | HEIR | HIPSS | HEIR - raw | HIPSS - raw |",
        "|---|---|---|---|---|---|---|---|",
    ]
    order = {mode: i for i, mode in enumerate(MODES)}
    for (mode, episodes), by_name in sorted(finals.items(), key=lambda item: (order[item[0][0]], item[0][1])):
        raw = by_name.get("raw", {})
        cells = [
            mean_interval(list(by_name.get(name, {}).values()), rate=True)
            for name in ("raw", "heir", "hipss")
        ]
        for name in ("heir", "hipss"):
            other = by_name.get(name, {})
            cells.append(mean_interval([other[seed] - raw[seed] for seed in sorted(raw) if seed in other]))
        lines.append(f"| {mode} | {episodes:,} | {len(raw)} | {' | '.join(cells)} |")
    return "\n".join(lines)


def offline_against(folder: Path, baseline: Path) -> str:
    """Markdown table of how the cells of ``folder`` differ from the same cells (mode, size, dataset,
    seed) of ``baseline``, another variant of the study: the difference paired by seed, with its 95 % t
    interval (0 for cells the two variants share, such as the raw ones of two reward rules)."""
    ours, theirs = offline_finals(folder), offline_finals(baseline)
    lines = [
        "| mode | episodes | dataset | seeds | here | baseline | here - baseline |",
        "|---|---|---|---|---|---|---|",
    ]
    order = {mode: i for i, mode in enumerate(MODES)}
    for key in sorted(ours.keys() & theirs.keys(), key=lambda k: (order[k[0]], k[1], k[2])):
        mode, episodes, name = key
        seeds = sorted(ours[key].keys() & theirs[key].keys())
        here, there = [ours[key][s] for s in seeds], [theirs[key][s] for s in seeds]
        gain = mean_interval([a - b for a, b in zip(here, there, strict=True)])
        label = name if name == "raw" else name.upper()
        lines.append(
            f"| {mode} | {episodes:,} | {label} | {len(seeds)} | {mean_interval(here, rate=True)} | "
            f"{mean_interval(there, rate=True)} | {gain} |"
        )
    return "\n".join(lines)


def report(runs: list[Path], figure: Path, title: str) -> None:
    """Markdown table and figure of a set of runs."""
    groups = group([load_curve(run) for run in runs])
    print(f"\n## {title}\n")
    print(markdown_table(groups))
    try:
        print(f"\nfigure: {plot(groups, figure)}")
    except ValueError as error:
        print(f"\n(no figure: {error})")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line, with a preset's values filled in where the option was not given."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--modes", nargs="+", choices=MODES, default=list(MODES))
    parser.add_argument(
        "--methods",
        nargs="+",
        choices=list(METHODS),
        default=list(METHODS),
        help="online: the learners; offline: the datasets (lcsac: the raw one)",
    )
    parser.add_argument("--seeds", nargs="+", type=int, default=[0])
    parser.add_argument(
        "--budget",
        type=int,
        help=f"true env steps per online cell (default {DEFAULT_BUDGET:,}; --preset quarter: a quarter of "
        "the paper's per mode)",
    )
    parser.add_argument("--cycles", type=int, default=50, help="cycles per epoch")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--episodes-per-worker", type=int, default=2, help="per worker per cycle")
    parser.add_argument("--updates-per-cycle", type=int, default=30)
    parser.add_argument("--eval-episodes", type=int, default=20)
    parser.add_argument(
        "--episodes",
        type=int,
        nargs="+",
        default=[2000],
        help="dataset sizes: episodes collected per mode (offline; one dataset per size)",
    )
    parser.add_argument(
        "--wrong-object-prob",
        type=float,
        default=WRONG_OBJECT_PROB,
        help="share of the collected episodes aimed at a wrong object (offline; another share than 0.5 "
        "names the datasets, e.g. default-1000-raw-w0.9)",
    )
    parser.add_argument(
        "--hipss-model-share",
        type=float,
        help="offline: relabel the HIPSS dataset with the model trained on the same mode's dataset of "
        "this wrong-object share (collected and relabelled when missing; datasets named "
        "...-hipss-w0.9-held-model0.5), for a dataset whose few successes teach its own model too little",
    )
    parser.add_argument("--offline-steps", type=int, default=5000, help="updates per offline cell")
    parser.add_argument(
        "--k",
        type=int,
        default=DEFAULT_K,
        help="offline: relabelled transitions per hindsight episode (lanro-relabel --k)",
    )
    parser.add_argument(
        "--bc-weight",
        type=float,
        help=f"offline: the behaviour-cloning weight (lanro-train --bc-weight; default {OFFLINE_BC_WEIGHT}, "
        "the offline default; TD3+BC's weighting with --bc-normalise is 0.4)",
    )
    parser.add_argument(
        "--bc-normalise",
        action="store_true",
        help="offline: divide the SAC part of the actor loss by the batch's mean |Q| (lanro-train "
        "--bc-normalise)",
    )
    parser.add_argument(
        "--relabel-reward",
        choices=["signal", "held"],
        help="offline: the reward rule of the relabelled datasets (lanro-relabel --relabel-reward; "
        "default signal, the paper's; --preset quarter: held)",
    )
    parser.add_argument(
        "--relabel-ratio",
        type=float,
        help="offline, on the relabelled datasets: this share of every batch is relabelled (default: "
        "uniform draws, where 2 relabelled transitions per episode are about 2 %% of a batch; --preset "
        "quarter: 0.25, the online share)",
    )
    parser.add_argument(
        "--final-episodes",
        type=int,
        default=0,
        help="evaluate every finished online cell's final policy on this many episodes (0: not; "
        "--preset quarter: 200)",
    )
    parser.add_argument("--skip-online", action="store_true")
    parser.add_argument("--skip-offline", action="store_true")
    parser.add_argument("--out", type=Path, default=Path("paper-runs"))
    parser.add_argument(
        "--results",
        type=Path,
        help="where the small files of finished cells are kept (default docs/results/paper, with "
        "--preset quarter docs/results/quarter)",
    )
    parser.add_argument(
        "--report", action="store_true", help="only print the tables and write the figures from --results"
    )
    parser.add_argument(
        "--against",
        type=Path,
        help="with --report: also compare the offline cells with those of another results folder (a "
        "variant of the study), paired by seed",
    )
    parser.add_argument(
        "--preset",
        choices=["small", "quarter"],
        help="small: --budget 5000 --cycles 25 --episodes 500 --offline-steps 1500 --eval-episodes 20; "
        "quarter: a quarter of the paper's env steps per mode (400 k / 600 k / 600 k / 1 M), "
        "--cycles 25 --episodes-per-worker 16 --updates-per-cycle 120 --eval-episodes 50 "
        "--final-episodes 200; offline: --episodes 250 1000 --wrong-object-prob 0.5 --offline-steps 3000 "
        "--relabel-ratio 0.25 --relabel-reward held",
    )
    args = parser.parse_args(argv)
    if args.results is None:
        args.results = RESULTS / ("quarter" if args.preset == "quarter" else "paper")
    if args.preset:  # options given explicitly still win, even when given their default value
        typed = given_options(parser, argv)
        for name, value in (SMALL if args.preset == "small" else QUARTER).items():
            if name not in typed:
                setattr(args, name, value)
    args.relabel_reward = args.relabel_reward or "signal"
    return args


def main() -> None:
    """Run the grid and print the tables."""
    args = parse_args()
    if args.report:
        for kind, title in (
            ("online", "online (the paper's setting)"),
            ("offline", "offline: raw vs HEIR vs HIPSS"),
        ):
            runs = kept(args.results / kind)
            if runs:
                report(runs, args.results / f"{kind}.png", title)
            if kind == "online" and list((args.results / kind).glob("*/eval-final-*.json")):
                print("\n## online: the final policies\n")
                print(final_table(args.results / kind))
            if kind == "offline" and runs:
                print("\n## offline: what relabelling gives (final evaluation, paired by seed)\n")
                print(offline_gains(args.results / kind))
            if kind == "offline" and runs and args.against:
                print(f"\n## offline: against {args.against} (final evaluation, paired by seed)\n")
                print(offline_against(args.results / kind, args.against / kind))
        return
    started = time.perf_counter()
    if not args.skip_online:
        report(online_grid(args), args.out / "online.png", "online (the paper's setting)")
    if not args.skip_offline:
        report(offline_grid(args), args.out / "offline.png", "offline: raw vs HEIR vs HIPSS datasets")
        print("\n## offline: what relabelling gives (final evaluation, paired by seed)\n")
        print(offline_gains(args.results / "offline"))
    print(f"\ntotal {time.perf_counter() - started:.0f} s")


if __name__ == "__main__":
    main()
