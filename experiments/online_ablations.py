"""Online ablations: one setting changed at a time against the trainer's defaults, from scratch, so
each choice of the sample-efficient configuration is a measured fact (docs/results.md, ablations).

    .venv/bin/python experiments/online_ablations.py --mode default --hindsight heir \\
        --variants base alpha-0.2 --epochs 10 --seeds 0
    .venv/bin/python experiments/online_ablations.py --report

Runs go to ``--out`` (scratch, resumable: a finished run is skipped, an interrupted one resumed); the
small files of each (``config.json``, ``metrics.jsonl``) are copied after every run into
``results/ablations/<mode>-<hindsight>-<variant>-s<seed>/``, so the report regenerates from the
repository. ``--report`` prints the success at fixed env-step budgets for every copied run, and for
every variant of the grid's loop (``quarter-*``) its final policy against the grid cell of the same
mode, method and seed in the grid's first configuration (``results/quarter-entropy-3/online/``,
target entropy -3), the difference paired by seed; a variant of the grid as it runs now (``grid-*``,
target entropy 0) is paired with ``results/quarter/online/`` instead.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from grid_cells import METHODS, MODES, final_evaluation, run_cell
from grid_tables import mean_interval
from lanro.train.config import HINDSIGHT_MODES
from results_files import RESULTS as ALL_RESULTS
from results_files import keep

RESULTS = ALL_RESULTS / "ablations"
# the grid the ablations of its loop were run against: its first configuration, whose temperature
# steered towards -|A| = -3 (lanro-train's online default then; 0 since, docs/results.md)
GRID = ALL_RESULTS / "quarter-entropy-3" / "online"
# the grid as it runs now (target entropy 0): variants named grid-* change one of its cells and are
# paired with it
CURRENT_GRID = ALL_RESULTS / "quarter" / "online"
CURRENT = "grid-"
# the base every variant changes: lanro-train's defaults when the ablations were run (50 cycles of 2
# episodes per worker and 30 updates, the fixed share); argparse lets a variant's option win
BASE = ["--cycles", "50", "--episodes-per-worker", "2", "--updates-per-cycle", "30"]
# and the temperature's target then, -|A| = -3 (online 0 since), wherever the temperature is tuned
FIRST_TARGET_ENTROPY = ["--target-entropy", "-3"]
# the authors' loop (16 episodes per worker per cycle) with 4x its updates and the fixed share: the
# configuration chosen (lanro-train's defaults now, at 25 cycles per epoch)
PAPER_LOOP_4X_FIXED = [
    "--episodes-per-worker",
    "16",
    "--updates-per-cycle",
    "120",
    "--relabel-share",
    "fixed",
]
# the grid's first cells (experiments/paper_experiment.py --preset quarter, results/quarter-entropy-3/):
# 25 cycles, 40,000 env steps per epoch
QUARTER = ["--cycles", "25", *PAPER_LOOP_4X_FIXED]
# the offline study's learner: each hindsight episode's approach relabelled, then also the achieving
# transitions cloned
APPROACH = ["--strategy", "final", "--k", "50"]
SELF_IMITATION = [*APPROACH, "--bc-on", "achieving", "--bc-weight", "10"]
# each variant: the options it adds to the base
VARIANTS: dict[str, list[str]] = {
    "base": [],
    "alpha-0.2": ["--alpha", "0.2"],
    "alpha-0.05": ["--alpha", "0.05"],
    "batch-256": ["--batch-size", "256"],
    "utd-2x": ["--updates-per-cycle", "60"],
    "strategy-final": ["--strategy", "final"],
    "k-8": ["--k", "8"],
    "n-step-3": ["--n-step", "3"],
    "n-step-5": ["--n-step", "5", "--relabel-share", "capped"],  # run while capped was the only share
    "n-step-5-alpha-0.2": ["--n-step", "5", "--alpha", "0.2"],
    "n-step-3-alpha-0.05": ["--n-step", "3", "--alpha", "0.05"],
    "layers-3": ["--hidden-layers", "3"],
    "share-fixed": ["--relabel-share", "fixed"],
    # the authors' loop (16 episodes per worker per cycle) with 4x its updates: 80,000 env steps and
    # 6,000 updates per epoch
    "paper-loop-4x-updates": ["--episodes-per-worker", "16", "--updates-per-cycle", "120"],
    "paper-loop-8x-updates-batch-512": [
        "--episodes-per-worker",
        "16",
        "--updates-per-cycle",
        "240",
        "--batch-size",
        "512",
    ],
    "paper-loop-4x-updates-fixed": PAPER_LOOP_4X_FIXED,
    "layers-3-alpha-0.05": ["--hidden-layers", "3", "--alpha", "0.05"],
    "paper-loop-4x-updates-fixed-alpha-0.05": [*PAPER_LOOP_4X_FIXED, "--alpha", "0.05"],
    "paper-loop-4x-updates-fixed-held": [*PAPER_LOOP_4X_FIXED, "--relabel-reward", "held"],
    # the grid's cells with relabelled goals rewarded wherever they hold
    "quarter-held": [*QUARTER, "--relabel-reward", "held"],
    # the grid's cells with one more change each: an ensemble of five critics whose target takes the
    # minimum over two drawn at random (REDQ's rule), 8 relabelled transitions per hindsight episode,
    # the final and episode relabelling strategies
    "quarter-critics-5": [*QUARTER, "--critics", "5", "--target-critics", "2"],
    "quarter-k-8": [*QUARTER, "--k", "8"],
    "quarter-strategy-final": [*QUARTER, "--strategy", "final"],
    "quarter-strategy-episode": [*QUARTER, "--strategy", "episode"],
    # every step of a hindsight episode up to its signal step relabelled (the approach to the object it
    # touched): offline, cloning those transitions grounds the words (docs/results.md, the offline study)
    "quarter-strategy-final-k-50": [*QUARTER, *APPROACH],
    # and its relabelled approaches and the run's own successes imitated (self-imitation, --bc-on
    # achieving): offline the same cloning is what turns relabelled data into a gain
    "quarter-self-imitation": [*QUARTER, *SELF_IMITATION],
    # the grid's cells with the temperature steered towards a higher entropy (0 instead of -|A| = -3):
    # in every mode harder than Default the tuned temperature falls to about 0.003 within 80 k env steps
    "quarter-target-entropy-0": [*QUARTER, "--target-entropy", "0"],
    # the grid's cells with the instruction gating the observation features (networks.LanguageGate): in
    # the harder modes the critic values the named and the other object alike
    "quarter-language-gate": [*QUARTER, "--language-gate"],
    # the grid's cells as they run now (target entropy 0) with the offline study's learner: the
    # approach relabelled, then also it and the run's own successes imitated. Under -3 the imitation
    # collapsed the policy as the temperature fell to 0.0003; under 0 both still hurt (docs/results.md)
    "grid-strategy-final-k-50": [*QUARTER, *APPROACH],
    "grid-self-imitation": [*QUARTER, *SELF_IMITATION],
    # the grid's cells with a sixth of the relabelled share: in ColorShape HEIR's expert labels about a
    # quarter of the episodes HIPSS's model does (1,242-1,424 against 5,580-5,840 by 1 M env steps), so
    # at 0.25 each of its relabelled transitions is drawn about four times as often; 0.06 gives them
    # HIPSS's rate of draws, a test of whether that repetition holds HEIR's critic flat
    "grid-relabel-ratio-0.06": [*QUARTER, "--relabel-ratio", "0.06"],
}
BUDGETS = (50_000, 100_000, 200_000, 400_000)


def ablation_cell(
    mode: str, hindsight: str, variant: str, seed: int, epochs: int, eval_episodes: int
) -> list[str]:
    """The ``lanro-train`` options of one ablation run."""
    return [
        "--online",
        "--mode",
        mode,
        "--hindsight",
        hindsight,
        "--seed",
        str(seed),
        "--epochs",
        str(epochs),
        "--eval-episodes",
        str(eval_episodes),
        "--threads",
        "1",
        *BASE,
        *([] if "--alpha" in VARIANTS[variant] or variant.startswith(CURRENT) else FIRST_TARGET_ENTROPY),
        *VARIANTS[variant],
    ]


def success_at(rows: list[dict], budget: int) -> float | None:
    """The evaluation success of the last epoch within ``budget`` true env steps."""
    within = [row for row in rows if row.get("env_steps", 0) <= budget]
    if not within or rows[-1]["env_steps"] < budget * 0.999:
        return None
    return within[-1].get("eval_success")


def report() -> None:
    """One markdown row per copied run: success at each budget, the best epoch, the time."""
    header = " | ".join(f"{b // 1000} k" for b in BUDGETS)
    print(f"| run | {header} | best (env steps) | final policy (95 % Wilson) | time |")
    print("|---|" + "---|" * (len(BUDGETS) + 3))
    for folder in sorted(RESULTS.glob("*")):
        path = folder / "metrics.jsonl"
        if not path.is_file():
            continue
        rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
        if not rows:
            continue
        cells = []
        for budget in BUDGETS:
            value = success_at(rows, budget)
            cells.append("" if value is None else f"{value:.2f}")
        best = max(rows, key=lambda row: row.get("eval_success", 0))
        minutes = rows[-1].get("seconds", 0) / 60
        final = ""
        for summary_path in sorted(folder.glob("eval-final-*.json")):
            summary = json.loads(summary_path.read_text())
            low, high = summary["success_ci95"]
            final = f"{summary['success_rate']:.2f} ({low:.2f}-{high:.2f}), {summary['episodes']} episodes"
        print(
            f"| {folder.name} | "
            + " | ".join(cells)
            + f" | {best['eval_success']:.2f} ({best['env_steps']:,})"
            f" | {final} | {minutes:.0f} min |"
        )


def final_success(folder: Path) -> float | None:
    """The success of a run's final policy over its largest kept final evaluation, if any."""
    summaries = sorted(folder.glob("eval-final-*.json"), key=lambda p: int(p.stem.rsplit("-", 1)[1]))
    if not summaries:
        return None
    return float(json.loads(summaries[-1].read_text())["success_rate"])


def against_grid(ablations: Path = RESULTS, grid: Path = GRID, current: Path = CURRENT_GRID) -> str:
    """Markdown table of every variant of the grid's loop against the grid: per variant, mode and
    method, the final policies of the variant's seeds and of the grid's cells of the same seeds, and
    the difference paired by seed with its 95 % t interval; then each variant over all its pairs.
    ``quarter-*`` variants pair with the grid's first configuration (``grid``), ``grid-*`` variants
    with the grid as it runs now (``current``)."""
    method_of = {hindsight: method for method, hindsight in METHODS.items()}
    pairs: dict[tuple[str, str, str], dict[int, tuple[float, float]]] = {}
    folders = [*ablations.glob("*-quarter-*-s*"), *ablations.glob(f"*-{CURRENT}*-s*")]
    for folder in sorted(folders):
        head, _, seed = folder.name.rpartition("-s")
        mode, hindsight, variant = head.split("-", 2)
        method = method_of.get(hindsight)
        here = final_success(folder)
        if method is None or here is None or not seed.isdigit():
            continue
        paired = current if variant.startswith(CURRENT) else grid
        there = final_success(paired / f"{mode}-{method}-{seed}")
        if there is not None:
            pairs.setdefault((variant, mode, method), {})[int(seed)] = (here, there)
    lines = [
        "| variant | mode | method | seeds | variant's final policy | the grid's | variant - grid (paired) |",
        "|---|---|---|---|---|---|---|",
    ]
    order = {mode: i for i, mode in enumerate(MODES)}
    by_variant: dict[str, list[tuple[float, float]]] = {}
    for (variant, mode, method), by_seed in sorted(
        pairs.items(), key=lambda i: (i[0][0], order[i[0][1]], i[0][2])
    ):
        seeds = sorted(by_seed)
        here = [by_seed[s][0] for s in seeds]
        there = [by_seed[s][1] for s in seeds]
        by_variant.setdefault(variant, []).extend(by_seed[s] for s in seeds)
        lines.append(
            f"| {variant} | {mode} | {method.upper()} | {', '.join(map(str, seeds))} | "
            f"{mean_interval(here, rate=True)} | {mean_interval(there, rate=True)} | "
            f"{mean_interval([a - b for a, b in zip(here, there, strict=True)])} |"
        )
    for variant, both in sorted(by_variant.items()):
        if len(both) > 1:
            gains = [a - b for a, b in both]
            lines.append(f"| {variant} | every cell | | {len(both)} pairs | | | {mean_interval(gains)} |")
    return "\n".join(lines)


def main() -> None:
    """Run the asked variants one after another, then print the report."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--mode", choices=MODES, default="default", help="the environment's mode")
    parser.add_argument(
        "--hindsight",
        choices=HINDSIGHT_MODES,
        default="heir",
        help="lanro-train --hindsight of every run",
    )
    parser.add_argument(
        "--variants",
        nargs="+",
        choices=list(VARIANTS),
        default=["base"],
        metavar="VARIANT",
        help="the variants to run, one after another (the VARIANTS table of this script): "
        + ", ".join(VARIANTS),
    )
    parser.add_argument("--seeds", nargs="+", type=int, default=[0], help="the seeds of each variant")
    parser.add_argument(
        "--epochs",
        type=int,
        default=10,
        help="epochs (10,000 env steps each by default; 80,000 in the paper loop)",
    )
    parser.add_argument("--eval-episodes", type=int, default=50, help="evaluation episodes after every epoch")
    parser.add_argument(
        "--final-episodes",
        type=int,
        default=0,
        help="evaluate every finished run's final policy on this many episodes (0: not), kept beside its "
        "metrics as eval-final-N.json",
    )
    parser.add_argument(
        "--out", type=Path, default=Path("ablation-runs"), help="the scratch folder of the runs (resumable)"
    )
    parser.add_argument("--report", action="store_true", help="only print the report of the copied runs")
    args = parser.parse_args()
    if not args.report:
        for variant in args.variants:
            for seed in args.seeds:
                name = f"{args.mode}-{args.hindsight}-{variant}-s{seed}"
                cell = ablation_cell(
                    args.mode, args.hindsight, variant, seed, args.epochs, args.eval_episodes
                )
                started = time.perf_counter()
                settings = {
                    "mode": args.mode,
                    "hindsight": args.hindsight,
                    "seed": seed,
                    "epochs": args.epochs,
                }
                status = run_cell(args.out / name, cell, args.epochs, "epoch", settings)
                keep(args.out / name, RESULTS / name)
                if args.final_episodes:
                    final_evaluation(args.out / name, RESULTS / name, args.final_episodes)
                print(f"{name}: {status} ({time.perf_counter() - started:.0f} s)", flush=True)
    report()
    print()
    print(against_grid())


if __name__ == "__main__":
    main()
