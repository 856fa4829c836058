"""Learning curves of several runs grouped by method: mean and standard error over seeds against true
env steps (updates for offline runs), as a PNG like the paper's figures, and a markdown table of the
final success."""

from __future__ import annotations

import itertools
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lanro.datasets.provenance import recorded_mode
from lanro.runtime.run_dir import RunDirectory, RunError

METHOD_NAMES = {"none": "LCSAC", "heir": "HEIR", "hipss": "HIPSS", "heir+hipss": "HEIR+HIPSS"}


@dataclass(frozen=True)
class RunCurve:
    """One run's evaluation curve."""

    path: Path
    method: str
    mode: str
    seed: int
    x: np.ndarray
    success: np.ndarray
    x_label: str


def method_of(config: dict) -> tuple[str, str]:
    """(method label, x axis) of a run from its resolved config."""
    bc = config.get("sac", {}).get("bc_weight", 0.0)
    if config.get("trainer") == "online":
        label = METHOD_NAMES.get(config.get("hindsight", "none"), config.get("hindsight", "?"))
        if config.get("prefill"):
            label += " + prefill " + ", ".join(Path(d).name for d in config["prefill"])
        return label + (f" + BC {bc:g}" if bc else ""), "env_steps"
    datasets = ", ".join(Path(d).name for d in config.get("datasets", []))
    return f"offline {'BC ' + format(bc, 'g') if bc else 'SAC'} ({datasets})", "updates"


def mode_of(config: dict) -> str:
    """The run's mode: from its config (online) or its first dataset's metadata (offline)."""
    if config.get("mode"):
        return config["mode"]
    for dataset in config.get("datasets", []):
        mode = recorded_mode(Path(dataset))
        if mode is not None:
            return mode
    return "?"


def load_curve(path: str | Path) -> RunCurve:
    """Read a run directory's config and metrics."""
    run = RunDirectory.open(path)
    config, rows = run.config, run.metrics()
    if not rows:
        raise RunError(f"{run.path} has no evaluation yet (metrics.jsonl is empty)")
    label, axis = method_of(config)
    mode = mode_of(config)
    return RunCurve(
        path=run.path,
        method=label,
        mode=mode,
        seed=int(config.get("seed", 0)),
        x=np.array([row.get(axis, 0) for row in rows], dtype=np.float64),
        success=np.array([row["eval_success"] for row in rows], dtype=np.float64),
        x_label="true env steps" if axis == "env_steps" else "updates",
    )


def group(curves: list[RunCurve]) -> dict[tuple[str, str], list[RunCurve]]:
    """Curves by (mode, method)."""
    groups: dict[tuple[str, str], list[RunCurve]] = defaultdict(list)
    for curve in curves:
        groups[(curve.mode, curve.method)].append(curve)
    return dict(sorted(groups.items()))


def aggregate(curves: list[RunCurve]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x points every run reached, and the mean and standard error of success there."""
    length = min(len(c.x) for c in curves)
    x = curves[0].x[:length]
    values = np.stack([c.success[:length] for c in curves])
    mean = values.mean(axis=0)
    error = values.std(axis=0, ddof=1) / np.sqrt(len(curves)) if len(curves) > 1 else np.zeros(length)
    return x, mean, error


def seed_count(curves: list[RunCurve]) -> str:
    """Distinct seeds, and the number of runs where some share a seed: ``2`` or ``2 (3 runs)``."""
    seeds = len({c.seed for c in curves})
    return str(seeds) if seeds == len(curves) else f"{seeds} ({len(curves)} runs)"


def markdown_table(groups: dict[tuple[str, str], list[RunCurve]]) -> str:
    """Final success per group: the mean, ± the standard error over runs where there are several;
    then a note for every group whose runs were cut to the shortest one."""
    lines = ["| mode | method | seeds | final success | at |", "|---|---|---|---|---|"]
    notes = []
    for (mode, method), curves in groups.items():
        x, mean, error = aggregate(curves)
        spread = f" ± {error[-1]:.2f}" if len(curves) > 1 else ""
        lines.append(
            f"| {mode} | {method} | {seed_count(curves)} | {mean[-1]:.2f}{spread} | "
            f"{int(x[-1]):,} {curves[0].x_label} |"
        )
        longest = max(curves, key=lambda c: len(c.x))
        if len(longest.x) > len(x):
            notes.append(
                f"note: {mode} {method}: cut to the shortest run ({len(x)} evaluations, up to "
                f"{int(x[-1]):,}); {longest.path.name} has {len(longest.x)} (up to {int(longest.x[-1]):,})"
            )
    return "\n".join(lines + (["", *notes] if notes else []))


def plot(groups: dict[tuple[str, str], list[RunCurve]], path: Path) -> Path:
    """One panel per mode (online and offline apart), one line (mean, shaded standard error) per method;
    saved as PNG."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise RunError("--plot needs matplotlib: pip install -e '.[plot]'") from None
    panels = sorted({(mode, curves[0].x_label) for (mode, _), curves in groups.items()})
    figure, axes = plt.subplots(1, len(panels), figsize=(5.5 * len(panels), 3.8), squeeze=False)
    for axis, (mode, x_label) in zip(axes[0], panels, strict=True):
        styles = itertools.cycle(itertools.product("os^Dv", ["-", "--", ":", "-."]))
        for (group_mode, method), curves in groups.items():
            if group_mode != mode or curves[0].x_label != x_label:
                continue
            x, mean, error = aggregate(curves)
            style = next(styles)  # markers and dashes apart: a one-point run shows, lines do not hide
            axis.plot(x, mean, label=f"{method} ({seed_count(curves)})", marker=style[0], linestyle=style[1])
            axis.fill_between(x, mean - error, mean + error, alpha=0.2)
            axis.set_xlabel(curves[0].x_label)
        axis.set_title(f"{mode} ({'online' if x_label == 'true env steps' else 'offline'})")
        axis.set_ylabel("success rate")
        axis.set_ylim(0, 1)
        axis.grid(alpha=0.3)
        axis.legend(fontsize=8)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp.png")
    try:
        figure.savefig(tmp, dpi=120)
        tmp.replace(path)
    finally:
        plt.close(figure)
        tmp.unlink(missing_ok=True)
    return path
