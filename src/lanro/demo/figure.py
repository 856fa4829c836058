"""The demo's verdict as a figure: each policy's success on fresh episodes with its 95 % interval."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from lanro.demo.verdict import Arm
from lanro.eval.compare import pyplot, save_png

if TYPE_CHECKING:  # matplotlib is optional (the plot extra)
    from matplotlib.figure import Figure


def draw_verdict(arms: list[Arm], seed: int, colours: dict[str, str] | None = None) -> Figure:
    """One row per arm, the first on top: its success rate as a marker, its Wilson interval as a bar, and
    both written beside it; ``colours`` by arm label (the learning curves' colours; else grey)."""
    plt = pyplot()
    figure, axis = plt.subplots(figsize=(6.0, 0.6 * len(arms) + 1.4))
    rows = list(range(len(arms)))[::-1]
    for row, arm in zip(rows, arms, strict=True):
        low, high = arm.interval()
        error = [[arm.rate - low], [high - arm.rate]]
        axis.errorbar(
            arm.rate,
            row,
            xerr=error,
            fmt="o",
            color=(colours or {}).get(arm.label, "grey"),
            capsize=4,
            markersize=7,
        )
        text = f"{arm.rate:.2f} ({low:.2f}-{high:.2f})"
        axis.annotate(text, (high, row), xytext=(6, 0), textcoords="offset points", va="center", fontsize=8)
    axis.set_yticks(rows, [arm.label for arm in arms])
    axis.set_xlim(0, 1)
    axis.set_ylim(-0.6, len(arms) - 0.4)
    axis.set_xlabel("success rate at the last step")
    episodes = "/".join(str(n) for n in sorted({arm.episodes for arm in arms}))
    axis.set_title(
        f"each policy on {episodes} fresh episodes (lanro-demo --seed {seed}); bars: 95 % Wilson interval",
        fontsize=9,
    )
    axis.grid(alpha=0.3, axis="x")
    figure.tight_layout()
    return figure


def plot_verdict(arms: list[Arm], seed: int, path: Path, colours: dict[str, str] | None = None) -> Path:
    """:func:`draw_verdict` saved as PNG at ``path`` (atomically)."""
    return save_png(draw_verdict(arms, seed, colours), path)
