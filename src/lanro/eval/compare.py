"""Learning curves of several runs grouped by method: the mean over seeds and its 95 % interval (Student's
t over seeds; a single run's own Wilson interval over its evaluation episodes) against true env steps
(updates for offline runs), as a PNG like the paper's figures, and a markdown table of the final
success."""

from __future__ import annotations

import io
import itertools
import textwrap
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING

import numpy as np

from lanro.atomic import replace_file
from lanro.datasets.provenance import recorded_mode
from lanro.env.modes import Mode
from lanro.runtime.run_dir import RunDirectory, RunError

if TYPE_CHECKING:  # matplotlib is optional (the plot extra)
    from matplotlib.figure import Figure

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
    interval: np.ndarray | None = None  # (n, 2): each evaluation's 95 % Wilson interval, where recorded
    eval_episodes: tuple[int, ...] = ()  # the episodes of each evaluation, where recorded


def method_of(config: dict) -> tuple[str, str]:
    """(method label, x axis) of a run from its resolved config."""
    bc = config.get("sac", {}).get("bc_weight", 0.0)
    if config.get("trainer") == "online":
        label = METHOD_NAMES.get(config.get("hindsight", "none"), config.get("hindsight", "?"))
        if config.get("prefill"):
            label += " + prefill " + ", ".join(Path(d).name for d in config["prefill"])
        return label + (f" + BC {bc:g}" if bc else ""), "env_steps"
    datasets = ", ".join(Path(d).name for d in config.get("datasets", []))
    cloned = " of achieving" if bc and config.get("bc_on", "all") == "achieving" else ""
    return f"offline {'BC ' + format(bc, 'g') + cloned if bc else 'SAC'} ({datasets})", "updates"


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
        interval=(
            np.array([row["eval_success_ci95"] for row in rows], dtype=np.float64)
            if all("eval_success_ci95" in row for row in rows)
            else None
        ),
        eval_episodes=tuple(int(row["eval_episodes"]) for row in rows if "eval_episodes" in row),
    )


def group(curves: list[RunCurve]) -> dict[tuple[str, str], list[RunCurve]]:
    """Curves by (mode, method)."""
    groups: dict[tuple[str, str], list[RunCurve]] = defaultdict(list)
    for curve in curves:
        groups[(curve.mode, curve.method)].append(curve)
    return dict(sorted(groups.items()))


# two-sided 95 % quantiles of Student's t for 1-10 degrees of freedom
T_95 = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228)


def t_quantile_95(degrees: int) -> float:
    """The two-sided 95 % quantile of Student's t (tabulated to 10 degrees of freedom, then the
    Cornish-Fisher expansion, within 1e-3)."""
    if degrees < 1:
        raise ValueError("Student's t needs at least 1 degree of freedom")
    if degrees <= len(T_95):
        return T_95[degrees - 1]
    z = 1.959964
    return (
        z
        + (z**3 + z) / (4 * degrees)
        + (5 * z**5 + 16 * z**3 + 3 * z) / (96 * degrees**2)
        + (3 * z**7 + 19 * z**5 + 17 * z**3 - 15 * z) / (384 * degrees**3)
    )


def t_half_width_95(values: np.ndarray, axis: int = 0) -> np.ndarray:
    """Half the width of the 95 % Student-t interval of the mean of ``values`` along ``axis`` (at least
    two values)."""
    count = values.shape[axis]
    return t_quantile_95(count - 1) * values.std(axis=axis, ddof=1) / np.sqrt(count)


def aggregate(curves: list[RunCurve]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """x points every run reached, the mean success there and its 95 % interval (low, high): Student's t
    over the runs when there are several, a single run's Wilson interval where it recorded one (else
    the point itself)."""
    length = min(len(c.x) for c in curves)
    x = curves[0].x[:length]
    values = np.stack([c.success[:length] for c in curves])
    mean = values.mean(axis=0)
    if len(curves) > 1:
        half = t_half_width_95(values)
        return x, mean, np.clip(mean - half, 0.0, 1.0), np.clip(mean + half, 0.0, 1.0)
    if curves[0].interval is not None:
        return x, mean, curves[0].interval[:length, 0], curves[0].interval[:length, 1]
    return x, mean, mean.copy(), mean.copy()


def seed_count(curves: list[RunCurve]) -> str:
    """Distinct seeds, and the number of runs where some share a seed: ``2`` or ``2 (3 runs)``."""
    seeds = len({c.seed for c in curves})
    return str(seeds) if seeds == len(curves) else f"{seeds} ({len(curves)} runs)"


def caption(groups: dict[tuple[str, str], list[RunCurve]]) -> str:
    """One line saying what the figure's points and bands stand on: the seeds per curve, the episodes
    per evaluation, and how each band was computed."""
    curves = [curve for members in groups.values() for curve in members]
    seeds = sorted({len({c.seed for c in members}) for members in groups.values()})
    episodes = sorted({n for curve in curves for n in curve.eval_episodes})
    seeds_text = f"{seeds[0]}" if len(seeds) == 1 else f"{seeds[0]}-{seeds[-1]}"
    seeds_text += " seed" + ("" if seeds == [1] else "s") + " per curve"
    if not episodes:
        episodes_text = "evaluation episodes not recorded"
    else:
        count = f"{episodes[0]}" if len(episodes) == 1 else f"{episodes[0]}-{episodes[-1]}"
        episodes_text = f"{count} evaluation episodes per point"
    bands = []
    if any(len(members) > 1 for members in groups.values()):
        bands.append("Student's t over seeds")
    if any(len(members) == 1 and members[0].interval is not None for members in groups.values()):
        bands.append("Wilson over a single run's episodes")
    band_text = f"bands: 95 % interval ({'; '.join(bands)})" if bands else "no intervals recorded"
    return f"{seeds_text}; {episodes_text}; {band_text}"


def markdown_table(groups: dict[tuple[str, str], list[RunCurve]]) -> str:
    """Final success per group: the mean and its 95 % interval (:func:`aggregate`; none for a single run
    that recorded none); then a note for every group whose runs were cut to the shortest one."""
    lines = ["| mode | method | seeds | final success (95 % interval) | at |", "|---|---|---|---|---|"]
    notes = []
    for (mode, method), curves in groups.items():
        x, mean, low, high = aggregate(curves)
        known = len(curves) > 1 or curves[0].interval is not None
        spread = f" ({low[-1]:.2f}-{high[-1]:.2f})" if known else ""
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


def pyplot() -> ModuleType:
    """matplotlib's pyplot on the file-only backend, or a one-line error saying how to install it."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise RunError("--plot needs matplotlib: pip install -e '.[plot]'") from None
    return plt


def step_label(value: float, _position: object = None) -> str:
    """An axis tick in whole units, thousands or millions: 500, 200 k, 1.5 M (not matplotlib's 1e6
    offset, which a reader of a panel can miss)."""
    for scale, unit in ((1_000_000, " M"), (1_000, " k")):
        if abs(value) >= scale:
            return f"{value / scale:g}{unit}"
    return f"{value:g}"


def draw(groups: dict[tuple[str, str], list[RunCurve]]) -> Figure:
    """The figure: one panel per mode (online and offline apart), one line (mean, shaded 95 % interval)
    per method, each method in one colour, marker and dash across every panel."""
    plt = pyplot()
    modes = [mode.value for mode in Mode]  # the paper's order: Default, Color, Shape, ColorShape
    panels = sorted(
        {(mode, curves[0].x_label) for (mode, _), curves in groups.items()},
        key=lambda panel: (modes.index(panel[0]) if panel[0] in modes else len(modes), panel),
    )
    figure, axes = plt.subplots(1, len(panels), figsize=(5.5 * len(panels), 3.8), squeeze=False)
    # one colour, marker and dash per method across every panel; markers and dashes apart, so a
    # one-point run shows and no line hides another
    methods = sorted({method for _, method in groups})
    # hollow markers, each method's a size smaller than the one before, so that markers on one point
    # nest instead of covering each other
    looks = zip(itertools.cycle("os^Dv"), itertools.cycle(["-", "--", ":", "-."]), strict=False)  # 20 apart
    styles = {method: (f"C{index % 10}", *next(looks)) for index, method in enumerate(methods)}
    sizes = {method: 4.0 + 2.5 * (len(methods) - 1 - index) for index, method in enumerate(methods)}
    for axis, (mode, x_label) in zip(axes[0], panels, strict=True):
        for (group_mode, method), curves in groups.items():
            if group_mode != mode or curves[0].x_label != x_label:
                continue
            x, mean, low, high = aggregate(curves)
            colour, marker, dash = styles[method]
            label = f"{method} ({seed_count(curves)})"
            axis.plot(
                x,
                mean,
                label=label,
                marker=marker,
                linestyle=dash,
                color=colour,
                markersize=sizes[method],
                fillstyle="none",
                markeredgewidth=1.5,
            )
            axis.fill_between(x, low, high, alpha=0.2, color=colour)
            axis.set_xlabel(curves[0].x_label)
        axis.xaxis.set_major_formatter(step_label)
        axis.set_title(f"{mode} ({'online' if x_label == 'true env steps' else 'offline'})")
        axis.set_ylabel("success rate")
        axis.set_ylim(0, 1)
        axis.grid(alpha=0.3)
        axis.legend(fontsize=8)
    lines = textwrap.wrap(caption(groups), width=int(15 * 5.5 * len(panels)))  # about 15 characters an inch
    figure.text(0.5, 0.01, "\n".join(lines), ha="center", va="bottom", fontsize=8)
    figure.tight_layout(rect=(0, 0.045 * len(lines) + 0.01, 1, 1))
    return figure


def save_png(figure: Figure, path: Path) -> Path:
    """Save ``figure`` as PNG at ``path`` atomically (a reader never sees half a file), then close it."""
    plt = pyplot()
    buffer = io.BytesIO()
    try:
        figure.savefig(buffer, format="png", dpi=120)
    finally:
        plt.close(figure)
    path.parent.mkdir(parents=True, exist_ok=True)
    replace_file(path, buffer.getvalue())  # flushed to disk: a full disk is an error, not a figure
    return path


def plot(groups: dict[tuple[str, str], list[RunCurve]], path: Path) -> Path:
    """:func:`draw` the figure and save it as PNG at ``path`` (atomically)."""
    return save_png(draw(groups), path)
