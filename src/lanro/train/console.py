"""What ``lanro-train`` shows while it trains and when it stops: progress bars over updates or env steps,
where a resumed run continues, the closing lines (the last evaluation, the kept best policy, HIPSS's
part in the run)."""

from __future__ import annotations

import time

import torch

from lanro.datasets.reader import LanroDataset
from lanro.env.core import EPISODE_STEPS
from lanro.progress import progress_bar
from lanro.runtime.run_dir import RunDirectory
from lanro.train.config import OfflineConfig, OnlineConfig
from lanro.train.offline import train_offline
from lanro.train.online import train_online

PROG = "lanro-train"


def run_offline(
    run: RunDirectory,
    config: OfflineConfig,
    resume: bool,
    datasets: list[LanroDataset] | None = None,
    device: torch.device | None = None,
) -> dict:
    """Offline training with a progress bar."""
    start = run.progress()["updates"] if resume and run.has_checkpoint() else 0
    bar = progress_bar(config.steps, "upd", "train offline")
    bar.update(start)

    def on_update(update: int, row: dict | None) -> None:
        bar.update(1)
        if row is not None:
            bar.set_postfix(eval_success=f"{row['eval_success']:.2f}", refresh=False)

    try:
        return train_offline(
            config, run, resume=resume, on_update=on_update, datasets=datasets, device=device
        )
    finally:
        bar.close()


def run_online(
    run: RunDirectory,
    config: OnlineConfig,
    resume: bool,
    prefill: list[LanroDataset] | None = None,
    device: torch.device | None = None,
) -> dict:
    """Online training with a progress bar over environment steps."""
    per_epoch = config.cycles * max(config.workers, 1) * config.episodes_per_worker * EPISODE_STEPS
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
        hipss = {}
        if config.hindsight != "none":
            hipss["relabelled"] = f"{state.relabelled_share:.0%}"
        if state.companion is not None:
            status = "active" if state.companion.active else "below gate"
            meaning = state.companion.validation.get("meaning")
            hipss["hipss"] = status if meaning is None else f"{status} ({meaning:.2f})"
        bar.set_postfix(
            updates=state.agent.updates,
            updates_per_s=f"{rate:.1f}",
            eval_success=latest["eval"],
            **hipss,
            refresh=False,
        )

    try:
        return train_online(config, run, resume=resume, on_cycle=on_cycle, prefill=prefill, device=device)
    finally:
        bar.close()


def best_policy_line(run: RunDirectory, best: dict) -> str:
    """Where the policy of the run's best evaluation is kept, and how to measure it without the bias of
    having been chosen on those evaluation episodes."""
    when = f"update {best['updates']}"
    if best.get("env_steps"):
        when += f", {best['env_steps']} env steps"
    return (
        f"the best evaluation, {best['eval_success']:.2f} at {when}, kept its policy in {run.best}; it was "
        f"chosen on these evaluation episodes, so measure it on others with lanro-eval --policy {run.best}"
    )


def finished(run: RunDirectory, config: OfflineConfig | OnlineConfig) -> bool:
    """Whether the run's last checkpoint holds all the work its config asks for."""
    progress = run.progress()
    if isinstance(config, OnlineConfig):
        return progress["epoch"] >= config.epochs
    return progress["updates"] >= config.steps


def resume_point(run: RunDirectory, config: OfflineConfig | OnlineConfig) -> str:
    """Where a resumed run continues from: its last checkpoint (work after it is done again)."""
    progress = run.progress()
    if finished(run, config):
        if isinstance(config, OnlineConfig):
            return (
                f"{run.path} has finished (epoch {config.epochs} of {config.epochs}): nothing to do "
                f"(--resume {run.path} --epochs N extends it)"
            )
        return f"{run.path} has finished (update {config.steps} of {config.steps}): nothing to do"
    if isinstance(config, OnlineConfig):
        return (
            f"resuming {run.path} after epoch {progress['epoch']} of {config.epochs} "
            f"({progress['env_steps']} env steps, {progress['updates']} updates); an interrupted epoch "
            "restarts from its beginning"
        )
    return (
        f"resuming {run.path} at update {progress['updates']} of {config.steps}; updates after the "
        "last checkpoint are done again"
    )


def hipss_state(rows: list[dict], gate: float) -> str:
    """Whether HIPSS took part in an online run: since which epoch, or never (and why)."""
    active = [index for index, row in enumerate(rows, 1) if row.get("hipss_active")]
    meanings = [row["hipss_meaning"] for row in rows if row.get("hipss_meaning") is not None]
    best = f"{max(meanings):.2f}" if meanings else "not measured yet (too few successful episodes)"
    if active:
        # each epoch relabels the whole replay with the newest model: the last row is what stands
        last = rows[-1]
        share = last.get("hipss_contact_share")
        of_contacts = f" ({share:.0%} of those with a wrong-object contact)" if share is not None else ""
        return (
            f"HIPSS active since epoch {active[0]} (held-out meaning accuracy >= gate {gate:g}); at the "
            f"end its labels stand on {int(last.get('hipss_labelled') or 0)} episodes of the replay"
            f"{of_contacts}"
        )
    return (
        f"HIPSS never passed its gate: best held-out meaning accuracy {best} < {gate:g}, so no transition "
        "was relabelled from its predictions; train longer (--epochs with --resume) or lower --hipss-gate"
    )


def closing_lines(run: RunDirectory, config: OfflineConfig | OnlineConfig, last: dict) -> list[str]:
    """What a run prints when it stops: its ``last`` evaluation with its interval and where its files are,
    where its best evaluation's policy is kept, and (HIPSS runs) whether HIPSS took part."""
    interval = last.get("eval_success_ci95")
    spread = f" (95 % interval {interval[0]:.2f}-{interval[1]:.2f})" if interval else ""
    lines = [
        f"run {run.path}: eval success {last.get('eval_success', float('nan')):.2f}{spread} after "
        f"{last.get('updates', 0)} updates and {last.get('env_steps', 0)} env steps; "
        f"checkpoint {run.agent_path}, metrics {run.path / 'metrics.jsonl'}"
    ]
    best = run.best_record()
    if best is not None:
        lines.append(f"{PROG}: {best_policy_line(run, best)}")
    if isinstance(config, OnlineConfig) and config.uses_hipss:
        lines.append(f"{PROG}: {hipss_state(run.metrics(), config.hipss_gate)}")
    return lines
