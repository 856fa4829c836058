"""The tables and figures of the paper's grid (``paper_experiment.py``), from its kept files alone: the
online cells' final policies, and what relabelling gives offline, paired by seed."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from grid_cells import MODES, last_metrics, metrics_rows
from lanro.eval.compare import METHOD_NAMES, group, load_curve, markdown_table, plot, t_half_width_95
from results_files import kept


def online_finals(folder: Path) -> dict[tuple[str, str], list[tuple[int, dict]]]:
    """(mode, method) -> (seed, final evaluation summary) of every online cell in ``folder`` that has
    one (``eval-final-N.json``)."""
    cells: dict[tuple[str, str], list[tuple[int, dict]]] = {}
    for summary_path in sorted(folder.glob("*/eval-final-*.json")):
        config = json.loads((summary_path.parent / "config.json").read_text())
        method = METHOD_NAMES.get(config["hindsight"], config["hindsight"])
        summary = json.loads(summary_path.read_text())
        cells.setdefault((config["mode"], method), []).append((config["seed"], summary))
    return cells


def final_table(folder: Path) -> str:
    """Markdown: the final policies' success per mode and method, the mean over seeds with its 95 %
    interval (Student's t), and each seed's own (Wilson, over its evaluation episodes)."""
    cells = online_finals(folder)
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


def online_against(folder: Path, baseline: Path) -> str:
    """Markdown table of the online cells (mode, method, seed) that ``folder`` and ``baseline`` (another
    configuration of the grid) both hold with a final evaluation of as many episodes: each cell's final
    policy in both and their difference, then the difference over every shared cell, paired, with its
    95 % t interval. Empty when they share none."""
    pairs = []
    for summary_path in sorted(folder.glob("*/eval-final-*.json")):
        other = baseline / summary_path.parent.name / summary_path.name
        if other.is_file():
            here = json.loads(summary_path.read_text())["success_rate"]
            there = json.loads(other.read_text())["success_rate"]
            pairs.append((summary_path.parent.name, here, there))
    if not pairs:
        return ""
    lines = ["| cell | here | baseline | here - baseline |", "|---|---|---|---|"]
    lines += [f"| {name} | {here:.3f} | {there:.3f} | {here - there:+.3f} |" for name, here, there in pairs]
    changes = [here - there for _, here, there in pairs]
    lower = sum(change < 0 for change in changes)
    lines.append(f"| every shared cell ({len(pairs)}, {lower} lower) | | | {mean_interval(changes)} |")
    return "\n".join(lines)


ONLINE_PAIRS = (("HEIR", "LCSAC"), ("HIPSS", "LCSAC"), ("HIPSS", "HEIR"))


def online_gains(folder: Path) -> str:
    """Markdown table of the online methods against each other per mode, paired by seed (a seed's runs
    share their first episodes and networks, so the difference is what the method did): each seed's
    difference of final policies, then their mean with its 95 % Student-t interval. Only final
    evaluations of as many episodes are paired; empty when no mode has a pair."""
    finals = {
        cell: {seed: (summary["success_rate"], summary["episodes"]) for seed, summary in runs}
        for cell, runs in online_finals(folder).items()
    }
    lines = [
        "| mode | difference | seeds | per seed | mean (95 % interval over seeds) |",
        "|---|---|---|---|---|",
    ]
    for mode in MODES:
        for first, second in ONLINE_PAIRS:
            ones, others = finals.get((mode, first), {}), finals.get((mode, second), {})
            seeds = [seed for seed in sorted(ones) if seed in others and ones[seed][1] == others[seed][1]]
            if not seeds:
                continue
            changes = [ones[seed][0] - others[seed][0] for seed in seeds]
            per_seed = ", ".join(
                f"s{seed} {change:+.3f}" for seed, change in zip(seeds, changes, strict=True)
            )
            interval = mean_interval(changes, signed=True)
            lines.append(f"| {mode} | {first} - {second} | {len(seeds)} | {per_seed} | {interval} |")
    return "\n".join(lines) if len(lines) > 2 else ""


def mean_interval(values: list[float], rate: bool = False, signed: bool = False) -> str:
    """'mean (low to high)': the mean and its 95 % Student-t interval, kept within 0 and 1 for a
    success ``rate`` (a difference of rates is not); ``signed``: to three decimals with their signs,
    for differences; the value alone for one, '-' for none."""
    if not values:
        return "-"
    number = "{:+.3f}" if signed else "{:.2f}"
    mean = sum(values) / len(values)
    if len(values) == 1:
        return number.format(mean)
    half = float(t_half_width_95(np.array(values)))
    low, high = mean - half, mean + half
    if rate:
        low, high = max(0.0, low), min(1.0, high)
    return f"{number.format(mean)} ({number.format(low)} to {number.format(high)})"


def offline_finals(folder: Path, which: str | None = None) -> dict[tuple[str, int, str], dict[int, float]]:
    """(mode, episodes, dataset) -> seed -> final success of the offline cells kept in ``folder``: their
    last evaluation, or with ``which`` ("final", "best") that policy's evaluation on fresh episodes
    (``eval-<which>-N.json``; cells without one are left out)."""
    finals: dict[tuple[str, int, str], dict[int, float]] = {}
    for run in kept(folder):
        mode, episodes, name, seed = run.name.rsplit("-", 3)
        if which is None:
            success = last_metrics(run)["eval_success"]
        else:
            summaries = sorted(run.glob(f"eval-{which}-*.json"))
            if not summaries:
                continue
            success = json.loads(summaries[0].read_text())["success_rate"]
        finals.setdefault((mode, int(episodes), name), {})[int(seed)] = success
    return finals


def offline_gains(folder: Path, which: str | None = None) -> str:
    """Markdown table of what relabelling gives offline: per mode and dataset size, each dataset's final
    success (mean over seeds, 95 % t interval) and the gain of HEIR and HIPSS over the raw dataset,
    paired by seed (the same seed trains on each dataset), with its interval; ``which``: as in
    :func:`offline_finals`."""
    finals: dict[tuple[str, int], dict[str, dict[int, float]]] = {}
    for (mode, episodes, name), by_seed in offline_finals(folder, which).items():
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


def offline_curves(folder: Path) -> str:
    """Markdown table of how offline learning moves through a cell's evaluations: per mode, dataset size
    and dataset, the mean over seeds at each evaluation, and the change from the first evaluation to the
    last, paired by seed, with its 95 % t interval; then every mode's cells pooled per dataset size,
    relabelled and raw apart (a fall where the data are few, a rise where there are enough, is the
    signature of overfitting the imitated transitions)."""
    curves: dict[tuple[str, int, str], list[list[dict]]] = {}
    for run in kept(folder):
        mode, episodes, name, _ = run.name.rsplit("-", 3)
        curves.setdefault((mode, int(episodes), name), []).append(metrics_rows(run))
    lines = [
        "| mode | episodes | dataset | seeds | mean success at each evaluation (updates) | last - first |",
        "|---|---|---|---|---|---|",
    ]
    order = {mode: i for i, mode in enumerate(MODES)}
    pooled: dict[tuple[int, bool], list[float]] = {}  # (episodes, raw) -> every cell's change
    for (mode, episodes, name), runs in sorted(
        curves.items(), key=lambda c: (order[c[0][0]], c[0][1], c[0][2])
    ):
        length = min(len(rows) for rows in runs)
        points = " / ".join(
            f"{np.mean([rows[i]['eval_success'] for rows in runs]):.2f} ({runs[0][i]['updates']:,})"
            for i in range(length)
        )
        changes = [rows[length - 1]["eval_success"] - rows[0]["eval_success"] for rows in runs]
        pooled.setdefault((episodes, name == "raw"), []).extend(changes)
        label = name if name == "raw" else name.upper()
        lines.append(
            f"| {mode} | {episodes:,} | {label} | {len(runs)} | {points} | {mean_interval(changes)} |"
        )
    for (episodes, raw), changes in sorted(pooled.items()):
        falls = sum(change < 0 for change in changes)
        label = "raw" if raw else "HEIR and HIPSS"
        lines.append(
            f"| every mode | {episodes:,} | {label} | {len(changes)} | {falls} of {len(changes)} cells "
            f"fall | {mean_interval(changes)} |"
        )
    return "\n".join(lines)


def offline_stopping(folder: Path) -> str:
    """Markdown table of keeping the best evaluation's policy instead of the last one, offline: per mode,
    dataset size and dataset, both policies measured on the same fresh episodes (``eval-final-N.json``
    and ``eval-best-N.json``), their difference paired by seed, and what the best policy's own
    evaluation said (chosen on it, so optimistic: the gap to its fresh measure is the selection's bias).
    Empty when no cell holds both."""
    lasts, bests = offline_finals(folder, "final"), offline_finals(folder, "best")
    cells: dict[tuple[str, int, str], list[tuple[float, float, float]]] = {}
    for (mode, episodes, name), last_by_seed in lasts.items():
        best_by_seed = bests.get((mode, episodes, name), {})
        for seed in sorted(last_by_seed.keys() & best_by_seed.keys()):
            rows = metrics_rows(folder / f"{mode}-{episodes}-{name}-{seed}")
            chosen = max(row["eval_success"] for row in rows)
            cells.setdefault((mode, episodes, name), []).append(
                (last_by_seed[seed], best_by_seed[seed], chosen)
            )
    if not cells:
        return ""
    lines = [
        "| mode | episodes | dataset | seeds | last policy | best evaluation's policy | best - last | "
        "its own evaluation |",
        "|---|---|---|---|---|---|---|---|",
    ]
    order = {mode: i for i, mode in enumerate(MODES)}
    for (mode, episodes, name), values in sorted(
        cells.items(), key=lambda c: (order[c[0][0]], c[0][1], c[0][2])
    ):
        last, best, chosen = ([value[i] for value in values] for i in range(3))
        label = name if name == "raw" else name.upper()
        gain = mean_interval([b - a for a, b in zip(last, best, strict=True)])
        lines.append(
            f"| {mode} | {episodes:,} | {label} | {len(values)} | {mean_interval(last, rate=True)} | "
            f"{mean_interval(best, rate=True)} | {gain} | {mean_interval(chosen, rate=True)} |"
        )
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
