"""``lanro-eval``: measure trained models. ``--hipss MODEL --dataset DATA`` reports a HIPSS model's
free-running accuracy (exact, per slot, meaning) and its colour and shape confusion."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from lanro.datasets.cli import data_root, resolve
from lanro.datasets.errors import DatasetError
from lanro.datasets.reader import LanroDataset
from lanro.eval.hipss_eval import evaluate_hipss
from lanro.relabel.hipss.checkpoint import CheckpointError, load_checkpoint
from lanro.relabel.hipss.metrics import format_metrics
from lanro.relabel.hipss.training import torch_threads

PROG = "lanro-eval"


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``lanro-eval``."""
    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Evaluate a trained HIPSS model on a dataset of its mode.",
        epilog="example: lanro-eval --hipss runs/hipss-cs-noisy --dataset data/cs-other --out evals/hipss-cs",
    )
    parser.add_argument("--hipss", required=True, help="HIPSS model directory (saved by lanro-relabel)")
    parser.add_argument("--dataset", required=True, help="dataset (path or name under --root)")
    parser.add_argument("--root", help="data root for dataset names (default $LANRO_DATA_ROOT or ./data)")
    parser.add_argument("--out", help="eval directory to write summary.json into")
    parser.add_argument("--json", action="store_true", help="print the JSON report instead of the table")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    return parser


def print_table(report: dict) -> None:
    """The readable summary."""
    print(
        f"HIPSS {report['model']} [{report['model_fingerprint']}] on {report['dataset']} ({report['mode']})"
    )
    if report["trained_on_this_dataset"]:
        print("  note: the model was trained on this dataset; only its held-out fifth is unseen")
    for key, title in (("successes", "successful episodes"), ("contacts", "wrong-object contacts vs expert")):
        part = report[key]
        print(f"  {title:<34} {format_metrics(part['metrics'])}")
    colours = report["contacts"].get("confusion", {}).get("colour") or report["successes"].get(
        "confusion", {}
    ).get("colour", {})
    mistakes = [
        f"{true}->{predicted} x{count}"
        for true, row in colours.items()
        for predicted, count in row.items()
        if predicted != true
    ]
    print(f"  colour confusions: {', '.join(mistakes) if mistakes else 'none'}")


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``lanro-eval``."""
    args = build_parser().parse_args(argv)
    if args.threads < 1:
        print(f"{PROG}: error: --threads must be at least 1", file=sys.stderr)
        return 2
    try:
        checkpoint = load_checkpoint(args.hipss)
        dataset = LanroDataset(resolve(args.dataset, data_root(args.root)))
        with torch_threads(args.threads):
            report = evaluate_hipss(checkpoint, dataset)
    except (DatasetError, CheckpointError) as error:
        print(f"{PROG}: error: {error}", file=sys.stderr)
        return 1
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        tmp = out / ".summary.json.tmp"
        tmp.write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
        tmp.replace(out / "summary.json")
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print_table(report)
        if args.out:
            print(f"  summary written to {Path(args.out) / 'summary.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
