"""One cell of the paper's grid (``paper_experiment.py``): a ``lanro-train`` run that is started, resumed
or reused, the last only while its command still resolves to the config the run was trained with, and
its final policy's evaluation."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from lanro.commands import given_options
from lanro.eval.cli import main as evaluate
from lanro.runtime.run_dir import INPUT_FINGERPRINTS
from lanro.train.arguments import build_parser, check_options
from lanro.train.cli import main as train
from lanro.train.config import OfflineConfig, OnlineConfig
from lanro.train.run_settings import new_config, offline_config
from results_files import portable_report

METHODS = {"lcsac": "none", "heir": "heir", "hipss": "hipss"}  # the grid's methods: lanro-train --hindsight
MODES = ("default", "color", "shape", "colorshape")


def metrics_rows(run: Path) -> list[dict]:
    """The run's metrics rows, one per evaluation (none before its first, or without the file)."""
    path = run / "metrics.jsonl"
    if not path.is_file():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def last_metrics(run: Path) -> dict | None:
    """The run's last metrics row (None before its first evaluation)."""
    rows = metrics_rows(run)
    return rows[-1] if rows else None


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
    """Whether the repository already keeps this cell finished (``results``), trained with these
    ``settings`` (config.json fields, ``sac.bc_weight`` for a nested one; ``dataset``: the name of its
    one dataset; ``dataset_fingerprint``: its content, compared where the run recorded it, runs from
    before the record matched by name alone; ``online_config`` / ``offline_config``: the whole config a
    cell's command resolves to, an offline one without its datasets' paths, so that a changed default
    of ``lanro-train`` runs the cell again instead of reusing it). Then the grid reuses it, so a rerun
    in a fresh checkout (the scratch runs gone) only runs the cells that are missing."""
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
    fingerprint = expected.pop("dataset_fingerprint", None)  # and its content, where both are known
    recorded = config.get(INPUT_FINGERPRINTS)
    if fingerprint is not None and recorded is not None and recorded != [fingerprint]:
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


POLICIES = {"final": "", "best": "checkpoints/best"}  # which policy of a run: its last, its best evaluation's


def final_evaluation(run: Path, kept_to: Path, episodes: int, which: str = "final") -> dict:
    """The finished run's final policy (``which`` "final"), or the policy of its best evaluation ("best",
    kept by lanro-train in ``checkpoints/best``), on ``episodes`` evaluation episodes (``lanro-eval
    --policy``; its seeds are disjoint from the trainer's, so the best is not measured on the episodes
    it was chosen on), kept beside the run's metrics as ``eval-<which>-<episodes>.json``; skipped when
    kept already."""
    target = kept_to / f"eval-{which}-{episodes}.json"
    if not target.is_file():
        out = run.parent / f"{run.name}-eval-{which}-{episodes}"  # never inside the run: an input
        command = ["--policy", str(run / POLICIES[which]), "--episodes", str(episodes)]
        if evaluate([*command, "--out", str(out), "--overwrite"]) != 0:
            raise SystemExit(f"evaluating {run / POLICIES[which]} failed")
        report = portable_report(json.loads((out / "summary.json").read_text()), run)
        target.write_text(json.dumps(report, indent=2) + "\n")
    return json.loads(target.read_text())
