"""The paper's experiment as one command: modes x methods x seeds, online, then the same comparison
offline (collect once, relabel with HEIR and HIPSS, train on raw vs HEIR vs HIPSS datasets).

    .venv/bin/python experiments/paper_experiment.py --budget 20000 --seeds 0 1 --out paper-runs
    .venv/bin/python experiments/paper_experiment.py --modes default colorshape --methods lcsac hipss
    .venv/bin/python experiments/paper_experiment.py --preset small --out paper-runs-small
    .venv/bin/python experiments/paper_experiment.py --preset quarter --modes default --seeds 0 1 2

``--budget`` is the number of true env steps per online cell (rounded to whole epochs of ``--cycles``
cycles x workers x ``--episodes-per-worker`` episodes x 50 steps); ``--preset quarter`` gives each mode
a quarter of the paper's budget in the loop the ablations found (docs/results.md), and keeps its cells
in ``results/quarter/``; the paper used 1.6 M (Default), 2.4 M (Color, Shape) and
4.0 M (ColorShape) with 16 workers. Finished cells are skipped and interrupted ones resumed, so the
command can be rerun after a stop. At the end it prints the markdown tables and writes
``<out>/online.png`` and ``<out>/offline.png``. Every finished cell's ``config.json`` and
``metrics.jsonl`` are also kept in ``results/paper/`` (``--results`` elsewhere), and

    .venv/bin/python experiments/paper_experiment.py --report  # or --preset quarter --report

prints the tables and writes the figures from those files alone, so they regenerate from the
repository.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from grid_cells import (
    METHODS,
    MODES,
    final_evaluation,
    kept_finished,
    resolved_offline_config,
    resolved_online_config,
    run_cell,
    same_settings,
)
from grid_offline import (
    STUDY_BC_ON,
    STUDY_BC_WEIGHT,
    STUDY_K,
    STUDY_STRATEGY,
    WRONG_OBJECT_PROB,
    offline_cell,
    offline_grid,
)
from grid_tables import (
    final_table,
    offline_against,
    offline_curves,
    offline_gains,
    offline_stopping,
    online_against,
    online_gains,
    report,
)
from lanro.agent.lcsac import BC_ON
from lanro.commands import given_options
from lanro.env.core import EPISODE_STEPS
from lanro.train.config import OFFLINE_BC_WEIGHT
from results_files import RESULTS, keep, kept

DEFAULT_BUDGET = 20_000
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


def online_epochs(args: argparse.Namespace, mode: str) -> int:
    """Epochs of an online cell in ``mode``: its budget (``--budget``, or a quarter of the paper's with
    ``--preset quarter``) in whole epochs."""
    per_epoch = args.cycles * args.workers * args.episodes_per_worker * EPISODE_STEPS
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


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line, with a preset's values filled in where the option was not given."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--modes",
        nargs="+",
        choices=MODES,
        default=list(MODES),
        help="the environment's modes (default all four)",
    )
    parser.add_argument(
        "--methods",
        nargs="+",
        choices=list(METHODS),
        default=list(METHODS),
        help="online: the learners; offline: the datasets (lcsac: the raw one)",
    )
    parser.add_argument("--seeds", nargs="+", type=int, default=[0], help="the seeds of every cell")
    parser.add_argument(
        "--budget",
        type=int,
        help=f"true env steps per online cell (default {DEFAULT_BUDGET:,}; --preset quarter: a quarter of "
        "the paper's per mode)",
    )
    parser.add_argument("--cycles", type=int, default=50, help="cycles per epoch")
    parser.add_argument("--workers", type=int, default=2, help="online: rollout workers per cell")
    parser.add_argument("--episodes-per-worker", type=int, default=2, help="per worker per cycle")
    parser.add_argument(
        "--updates-per-cycle", type=int, default=30, help="online: gradient updates after every cycle"
    )
    parser.add_argument(
        "--eval-episodes",
        type=int,
        default=20,
        help="evaluation episodes after every online epoch and each of the three offline evaluations",
    )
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
        default=STUDY_K,
        help=f"offline: relabelled transitions per hindsight episode (lanro-relabel --k; default {STUDY_K}, "
        "the study's; lanro-relabel's own default is 50)",
    )
    parser.add_argument(
        "--strategy",
        choices=["future", "final", "episode"],
        default=STUDY_STRATEGY,
        help=f"offline: which steps of a hindsight episode are relabelled (lanro-relabel --strategy; default "
        f"{STUDY_STRATEGY}, the study's, where lanro-relabel's is final; another names the datasets, e.g. "
        "default-1000-heir-final-k50-held)",
    )
    parser.add_argument(
        "--bc-on",
        choices=list(BC_ON),
        default=STUDY_BC_ON,
        help=f"offline: the transitions behaviour cloning imitates (lanro-train --bc-on; default "
        f"{STUDY_BC_ON}, the study's, where lanro-train's is achieving: only those of episodes that "
        "achieve their instruction)",
    )
    parser.add_argument(
        "--bc-weight",
        type=float,
        default=STUDY_BC_WEIGHT,
        help=f"offline: the behaviour-cloning weight (lanro-train --bc-weight; default {STUDY_BC_WEIGHT:g}, "
        f"the study's, where lanro-train's is {OFFLINE_BC_WEIGHT:g}; TD3+BC's weighting with "
        "--bc-normalise is 0.4). The approach-cloning learner, lanro-relabel's and lanro-train's "
        "defaults: --strategy final --k 50 --bc-on achieving --bc-weight 100",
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
    parser.add_argument(
        "--offline-final-episodes",
        type=int,
        default=0,
        help="offline: evaluate every finished cell's last policy and the policy of its best evaluation "
        "(lanro-train's checkpoints/best, chosen among the cell's three evaluations) on this many fresh "
        "episodes each, kept as eval-final-N.json and eval-best-N.json (0: not)",
    )
    parser.add_argument("--skip-online", action="store_true", help="run only the offline study")
    parser.add_argument("--skip-offline", action="store_true", help="run only the online cells")
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("paper-runs"),
        help="the scratch folder of the runs and datasets (resumable)",
    )
    parser.add_argument(
        "--results",
        type=Path,
        help="where the small files of finished cells are kept (default results/paper, with "
        "--preset quarter results/quarter)",
    )
    parser.add_argument(
        "--report", action="store_true", help="only print the tables and write the figures from --results"
    )
    parser.add_argument(
        "--check-kept",
        action="store_true",
        help="only check that every cell kept under --results (default: every results folder) is still "
        "the config its grid command resolves to under today's defaults, so a rerun reuses it; lists "
        "the cells that are not and exits 1",
    )
    parser.add_argument(
        "--against",
        type=Path,
        help="with --report: also compare the cells with those of another results folder (a variant of "
        "the study, or the grid's first configuration), offline paired by seed, online by cell",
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
    args.check_root = args.results or RESULTS  # --check-kept: every results folder unless one is named
    if args.results is None:
        args.results = RESULTS / ("quarter" if args.preset == "quarter" else "paper")
    if args.preset:  # options given explicitly still win, even when given their default value
        typed = given_options(parser, argv)
        for name, value in (SMALL if args.preset == "small" else QUARTER).items():
            if name not in typed:
                setattr(args, name, value)
    args.relabel_reward = args.relabel_reward or "signal"
    return args


def stale_kept_cells(results: Path) -> list[Path]:
    """The kept cells under ``results`` whose ``config.json`` is no longer what their grid command
    resolves to under today's defaults: a rerun of the documented command would train them again
    instead of reusing them (the quarter grid's online cells, and every offline cell)."""
    stale = []
    online = parse_args(["--preset", "quarter", "--skip-offline"])
    for config_file in sorted(results.glob("quarter/online/*/config.json")):
        mode, method, seed = config_file.parent.name.split("-")
        whole = resolved_online_config(online_cell(online, mode, method, int(seed)))
        if not same_settings(config_file.parent, {"online_config": whole}):
            stale.append(config_file.parent)
    for config_file in sorted(results.glob("**/offline/*/config.json")):
        kept_config = json.loads(config_file.read_text(encoding="utf-8"))
        study = [
            "--offline-steps",
            str(kept_config["steps"]),
            "--eval-episodes",
            str(kept_config["eval_episodes"]),
        ]
        study += ["--bc-weight", str(kept_config["sac"]["bc_weight"])]
        study += ["--bc-normalise"] if kept_config["sac"]["bc_normalise"] else []
        study += ["--bc-on", kept_config["bc_on"]] if kept_config.get("bc_on", "all") != "all" else []
        relabelled = kept_config["relabel_ratio"] is not None
        study += ["--relabel-ratio", str(kept_config["relabel_ratio"])] if relabelled else []
        cell = offline_cell(
            parse_args(study), Path(kept_config["datasets"][0]), kept_config["seed"], relabelled
        )
        whole = resolved_offline_config(cell, kept_config["mode"])
        if not same_settings(config_file.parent, {"offline_config": whole}):
            stale.append(config_file.parent)
    return stale


def check_kept(results: Path) -> int:
    """``--check-kept``: print the stale kept cells; 1 if there are any."""
    stale = stale_kept_cells(results)
    for cell in stale:
        print(f"stale: {cell} (its grid command now resolves to another config)")
    print(f"{len(stale)} stale kept cells under {results}")
    return 1 if stale else 0


def main() -> None:
    """Run the grid and print the tables."""
    args = parse_args()
    if args.check_kept:
        raise SystemExit(check_kept(args.check_root))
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
                gains = online_gains(args.results / kind)
                if gains:
                    print("\n## online: the methods against each other (final policies, paired by seed)\n")
                    print(gains)
                against = online_against(args.results / kind, args.against / kind) if args.against else ""
                if against:
                    print(f"\n## online: against {args.against} (final policies, paired by cell)\n")
                    print(against)
            if kind == "offline" and runs:
                print("\n## offline: what relabelling gives (final evaluation, paired by seed)\n")
                print(offline_gains(args.results / kind))
            if kind == "offline" and runs:
                print(
                    "\n## offline: through the evaluations (mean over seeds; last - first paired by seed)\n"
                )
                print(offline_curves(args.results / kind))
            stopping = offline_stopping(args.results / kind) if kind == "offline" and runs else ""
            if stopping:
                print(
                    "\n## offline: the best evaluation's policy against the last (fresh episodes, paired)\n"
                )
                print(stopping)
                print(
                    "\n## offline: what relabelling gives, the best evaluation's policies (fresh episodes)\n"
                )
                print(offline_gains(args.results / kind, "best"))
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
