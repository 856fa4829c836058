"""The demo's verdict: each policy's success on fresh episodes with its interval, each relabelled dataset's
gain over the raw one with the interval of the difference, and what that means, in words."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from lanro.runtime.evaluation import difference_interval, wilson_interval


@dataclass(frozen=True)
class Arm:
    """One measured policy: its name in the verdict and its successes over fresh episodes."""

    label: str  # in the table
    description: str  # in a sentence: "the policy trained on {description}"
    successes: int
    episodes: int

    @property
    def rate(self) -> float:
        """Share of the episodes that succeeded."""
        return self.successes / self.episodes if self.episodes else 0.0

    def interval(self) -> tuple[float, float]:
        """95 % Wilson interval of :attr:`rate`."""
        return wilson_interval(self.successes, self.episodes)

    def against(self, baseline: Arm) -> tuple[float, float, float]:
        """This arm's rate minus ``baseline``'s, and the 95 % interval of that difference (Newcombe)."""
        low, high = difference_interval(self.successes, self.episodes, baseline.successes, baseline.episodes)
        return self.rate - baseline.rate, low, high


def arm_from_summary(label: str, description: str, summary: Path) -> Arm:
    """The arm measured by ``lanro-eval --policy ... --out DIR`` (its ``DIR/summary.json``)."""
    report = json.loads(summary.read_text())
    episodes = int(report["episodes"])
    return Arm(label, description, round(float(report["success_rate"]) * episodes), episodes)


def rate_text(arm: Arm) -> str:
    """``0.37 (0.31-0.44)``."""
    low, high = arm.interval()
    return f"{arm.rate:.2f} ({low:.2f}-{high:.2f})"


def gain_sentence(arm: Arm, baseline: Arm) -> str:
    """What the difference of ``arm`` over ``baseline`` says, given its 95 % interval."""
    difference, low, high = arm.against(baseline)
    interval = f"95 % interval {low:+.2f} to {high:+.2f}"
    if low > 0:
        return (
            f"Trained on {arm.description}, the policy beats the one trained on {baseline.description} by "
            f"{difference:.2f} ({interval}): larger than its interval, not evaluation noise."
        )
    if high < 0:
        return (
            f"Trained on {arm.description}, the policy falls below the one trained on {baseline.description} "
            f"by {-difference:.2f} ({interval})."
        )
    return (
        f"The policies trained on {arm.description} and on {baseline.description} are not told apart here "
        f"({difference:+.2f}, {interval}, which holds zero): the difference is within evaluation noise."
    )


def verdict(arms: list[Arm], baseline: Arm, chance: Arm) -> list[str]:
    """The verdict's lines: a table of every arm (``chance`` and ``baseline`` first), each other arm's
    difference from ``baseline``, then whether the best policy learned and whether each difference holds."""
    width = max(len(arm.label) for arm in [chance, baseline, *arms])
    lines = [f"  {arm.label:<{width}}  {rate_text(arm)}" for arm in (chance, baseline)]
    for arm in arms:
        difference, low, high = arm.against(baseline)
        lines.append(
            f"  {arm.label:<{width}}  {rate_text(arm)}   {difference:+.2f} against "
            f"{baseline.label} ({low:+.2f} to {high:+.2f})"
        )
    lines.append("")
    best = max([baseline, *arms], key=lambda arm: arm.rate)
    if best.interval()[0] > chance.interval()[1]:
        lines.append(
            f"The policy trained on {best.description} learned: {best.rate:.2f} against {chance.rate:.2f} "
            f"for {chance.description}, their intervals apart."
        )
    else:
        lines.append(f"No policy is clearly above {chance.description} ({chance.rate:.2f}) here.")
    return lines + [gain_sentence(arm, baseline) for arm in arms]


def gain_holds(arm: Arm, baseline: Arm) -> bool:
    """Whether ``arm`` beats ``baseline`` by more than the 95 % interval of the difference."""
    return arm.against(baseline)[1] > 0


def meaning(arms: list[Arm], baseline: Arm, wrong_share: float, final_episodes: int) -> str:
    """What the verdict means, in a few sentences: why relabelling helps when it does, and what one
    seed's intervals do not cover."""
    held = [arm.label for arm in arms if gain_holds(arm, baseline)]
    if held:
        why = (
            f"What it means: in the raw data {wrong_share:.0%} of the episodes touch the wrong object and "
            "count only as failures. Relabelled with what was actually done (HEIR: the expert's words; "
            "HIPSS: the words its model predicts from the states), their approaches become successes to "
            f"learn from, and the policies trained on them ({' and '.join(held)}) succeed far more often."
        )
    else:
        why = (
            "What it means: at this budget relabelling is not told apart from the raw data; more episodes "
            "and updates (the commands below) measure it."
        )
    return (
        f"{why} This is one training seed: the intervals cover the {final_episodes} evaluation episodes, not "
        "another seed's training; rerun with --seed 1 to check (docs/results.md#the-demo has seeds 0-2)."
    )


def verdict_record(arms: list[Arm], baseline: Arm, chance: Arm, seed: int) -> dict:
    """The verdict as JSON-ready data: every arm's rate and interval, each arm's difference from
    ``baseline`` with its interval and whether it holds."""

    def arm_record(arm: Arm) -> dict:
        low, high = arm.interval()
        return {
            "successes": arm.successes,
            "episodes": arm.episodes,
            "success_rate": arm.rate,
            "ci95": [low, high],
        }

    gains = {}
    for arm in arms:
        difference, low, high = arm.against(baseline)
        gains[arm.label] = {"difference": difference, "ci95": [low, high], "holds": gain_holds(arm, baseline)}
    return {
        "seed": seed,
        "arms": {arm.label: arm_record(arm) for arm in [chance, baseline, *arms]},
        f"against_{baseline.label}": gains,
    }
