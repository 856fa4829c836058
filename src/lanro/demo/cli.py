"""``lanro-demo``'s command line."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from lanro.commands import LanroArgumentParser, positive_int, refuse_options, run_main, seed_value
from lanro.demo.expert import run_expert
from lanro.demo.pipeline import FULL, QUICK, run_pipeline
from lanro.env import Mode

NEXT_STEPS = """
next:
  the same comparison, three seeds and two dataset sizes, about an hour here (--modes color shape
  colorshape adds the harder modes; docs/results.md#the-offline-study):
    .venv/bin/python experiments/paper_experiment.py --preset quarter --skip-online --modes default \\
        --episodes 500 1000 --wrong-object-prob 0.9 --hipss-model-share 0.5 --strategy final --k 50 \\
        --bc-on achieving --bc-weight 100 --seeds 0 1 2 --offline-final-episodes 200 --out study
  online, from scratch, as in the paper (docs/results.md, about 30 min per Default run here):
    lanro-train --online --mode default --hindsight heir --out runs/def-heir
  every command: docs/README.md"""


def build_parser() -> LanroArgumentParser:
    """``lanro-demo``'s arguments."""
    parser = LanroArgumentParser(
        prog="lanro-demo",
        description="Show what hindsight relabelling buys, in about 4 minutes on 2 cores: collect Default "
        "episodes that mostly touch the wrong object, relabel them with HEIR and with HIPSS, train offline "
        "on the raw and on each relabelled dataset, measure every policy on fresh episodes, and print a "
        "figure, a table and a verdict with 95 % intervals. --quick is a smoke run of every stage (online "
        "training too) in under a minute; --expert rolls out the scripted expert in every mode.",
        epilog="examples:\n  lanro-demo\n  lanro-demo --seed 1 --out demo-seed1\n  lanro-demo --quick\n"
        "  lanro-demo --expert --mode colorshape",
    )
    parser.add_argument("--out", type=Path, default=Path("demo-out"), help="where the pipeline writes")
    parser.add_argument("--overwrite", action="store_true", help="replace an earlier demo's output at --out")
    parser.add_argument(
        "--quick",
        action="store_true",
        help="a smoke run of every stage, online training too (its numbers mean nothing)",
    )
    parser.add_argument("--expert", action="store_true", help="only roll out the scripted expert per mode")
    parser.add_argument(
        "--seed", type=seed_value, default=0, help="seed of collection, training and evaluation"
    )
    parser.add_argument(
        "--workers", type=positive_int, default=2, help="worker processes for collection and rollouts"
    )
    parser.add_argument("--episodes", type=positive_int, default=3, help="with --expert: episodes per mode")
    parser.add_argument(
        "--mode",
        choices=[m.value for m in Mode],
        action="append",
        help="with --expert: mode(s) to run (default: all four)",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``lanro-demo``."""
    return run_main(
        build_parser(),
        argv,
        _main,
        on_interrupt=lambda args: (
            f"{args.out} holds the stages done so far: rerun with --overwrite to start over"
        ),
    )


def _main(args: argparse.Namespace, given: set[str]) -> int:
    if not args.expert:
        refuse_options(given, ("episodes", "mode"), "without --expert (they choose its roll-outs)")
        run_pipeline(args.out, QUICK if args.quick else FULL, args.seed, args.workers, args.overwrite)
        print(NEXT_STEPS)
        return 0
    refuse_options(
        given,
        ("quick", "out", "overwrite", "workers"),
        "to --expert (it rolls out the expert in this process)",
    )
    modes = [Mode(m) for m in args.mode] if args.mode else list(Mode)
    start = time.perf_counter()
    total = wins = 0
    for mode in modes:
        won, ran = run_expert(mode, args.episodes, args.seed)
        wins, total = wins + won, total + ran
    print(f"expert success at the final step: {wins}/{total} episodes ({time.perf_counter() - start:.1f} s)")
    return 0 if wins > 0 else 1
