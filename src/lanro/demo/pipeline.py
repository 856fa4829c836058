"""The demo's pipeline: every stage through the command users run (``lanro-collect``, ``lanro-relabel``,
``lanro-train``, ``lanro-eval``), on a budget measured to give a comparison that holds
(docs/results.md#the-demo)."""

from __future__ import annotations

import json
import shutil
import textwrap
import time
from dataclasses import dataclass
from pathlib import Path

from lanro import locking
from lanro.atomic import write_file
from lanro.commands import EXIT_GATE, EXIT_INTERRUPTED, EXIT_TERMINATED, UserError
from lanro.demo.verdict import Arm, arm_from_summary, meaning, verdict, verdict_record
from lanro.env import LanroEnv
from lanro.env.policies import make_policy
from lanro.ownership import MARKERS, check_own_place, check_replaceable
from lanro.runtime.evaluation import evaluate
from lanro.runtime.seeds import policy_eval_seed
from lanro.stopping import Terminated

MARKER = MARKERS["demo"][0]


@dataclass(frozen=True)
class Budget:
    """How much the demo collects, trains and measures."""

    episodes: int  # the study dataset: noisy-expert episodes aimed at the wrong object in most
    wrong_object_prob: float  # the share of them aimed at the other object
    model_episodes: int  # the dataset HIPSS learns from: noisy-expert episodes aimed at the named object
    updates: int  # offline gradient updates per dataset
    batch_size: int
    eval_every: int  # updates between the trainer's evaluations (the best one's policy is kept)
    eval_episodes: int  # episodes per trainer's evaluation
    final_episodes: int  # fresh episodes on which each kept policy is measured
    smoke: bool  # a smoke run: every stage, online training too, HIPSS relabelling below its gate


FULL = Budget(
    episodes=500,
    wrong_object_prob=0.9,
    model_episodes=250,
    updates=3000,
    batch_size=256,
    eval_every=500,
    eval_episodes=30,
    final_episodes=200,
    smoke=False,
)
QUICK = Budget(
    episodes=60,
    wrong_object_prob=0.9,
    model_episodes=40,
    updates=100,
    batch_size=128,
    eval_every=50,
    eval_episodes=5,
    final_episodes=20,
    smoke=True,
)
FINAL_EVAL_SEED = 1  # the trainer evaluates on seed set 0: the verdict's episodes are others
# each dataset's name in the verdict's table and in its sentences
DATASETS = {
    "def-raw": ("raw", "the raw data"),
    "def-heir": ("HEIR", "HEIR's relabelled data"),
    "def-hipss": ("HIPSS", "HIPSS's relabelled data"),
}


def step(title: str, code: int) -> None:
    """Stop the demo when a stage fails or was interrupted (the command has said why)."""
    if code == EXIT_INTERRUPTED:
        raise KeyboardInterrupt
    if code == EXIT_TERMINATED:
        raise Terminated
    if code != 0:
        raise SystemExit(f"lanro-demo: {title} failed (exit code {code})")


def fresh_directory(out: Path, overwrite: bool) -> None:
    """Create ``out`` for the demo; with ``overwrite``, replace an earlier demo's output there, but never
    a folder the demo did not make or one that holds files it did not write (the caller checked that
    ``out`` lies inside no dataset or run)."""
    if out.exists() or out.is_symlink():
        if not overwrite and not (out.is_dir() and not any(out.iterdir())):
            raise UserError(f"{out} already exists: choose another --out or pass --overwrite")
        check_replaceable(out, "demo")
        shutil.rmtree(out)
    out.mkdir(parents=True)
    (out / MARKER).touch()


def chance_arm(episodes: int, seed: int) -> Arm:
    """Uniform random actions on the verdict's own episodes: what a policy that learned nothing scores."""
    env = LanroEnv(mode="default")
    try:
        seeds = [policy_eval_seed(seed, index) for index in range(episodes)]
        result = evaluate(env, make_policy("random", env.layout, env.language), seeds)
    finally:
        env.close()
    return Arm("random", "uniform random actions", result.successes, result.episodes)


class Stages:
    """The demo's stages in order, each printing a numbered heading and its time."""

    def __init__(self, out: Path, budget: Budget, seed: int, workers: int) -> None:
        self.out, self.budget, self.seed, self.workers = out, budget, seed, workers
        self.data, self.runs, self.evals = out / "data", out / "runs", out / "evals"
        self.number = 0
        self.started = time.perf_counter()

    def heading(self, text: str) -> None:
        """Print the next stage's heading."""
        self.number += 1
        print(f"== {self.number}. {text}  [{time.perf_counter() - self.started:.0f} s]", flush=True)

    def collect(self) -> None:
        """The study dataset and the dataset HIPSS learns from."""
        from lanro.collect.cli import main as collect

        b = self.budget
        common = ["--mode", "default", "--policy", "noisy-expert", "--workers", str(self.workers)]
        self.heading(
            f"collect {b.episodes} Default episodes in which the noisy expert aims at the wrong object "
            f"{b.wrong_object_prob:.0%} of the time, with the expert's words for what it touched"
        )
        study = [
            "--episodes",
            str(b.episodes),
            "--wrong-object-prob",
            str(b.wrong_object_prob),
            "--hindsight",
        ]
        step(
            "collect",
            collect([*common, *study, "--seed", str(self.seed), "--out", str(self.data / "def-raw")]),
        )
        self.heading(
            f"collect {b.model_episodes} episodes aimed at the named object, for HIPSS to learn from"
        )
        model = ["--episodes", str(b.model_episodes), "--wrong-object-prob", "0"]
        model_seed = str(self.seed + 1_000_000)  # episodes apart from the study's
        step(
            "collect", collect([*common, *model, "--seed", model_seed, "--out", str(self.data / "def-model")])
        )

    def relabel(self) -> list[str]:
        """HEIR and HIPSS relabelled copies of the study dataset; the names of the datasets to train on."""
        from lanro.relabel.cli import main as relabel

        self.heading("relabel the wrong-object episodes with HEIR (the expert's words)")
        step(
            "HEIR",
            relabel(
                ["--with", "heir", "--in", str(self.data / "def-raw"), "--out", str(self.data / "def-heir")]
            ),
        )
        self.heading("train HIPSS on the aimed-right episodes, then relabel with its predicted words")
        model = self.runs / "hipss"
        train_model = ["--in", str(self.data / "def-model"), "--out", str(self.data / "def-model-hipss")]
        trained = relabel(
            ["--with", "hipss", *train_model, "--save-model", str(model), "--seed", str(self.seed), "--force"]
        )
        step("HIPSS training", trained)
        apply = ["--with", "hipss", "--model", str(model), "--in", str(self.data / "def-raw")]
        apply += ["--out", str(self.data / "def-hipss"), "--seed", str(self.seed)]
        if self.budget.smoke:
            apply.append("--force")
            print("   (--quick: the model learns from too few episodes to pass its gate; relabelled anyway)")
        code = relabel(apply)
        if code == EXIT_GATE:
            print("   HIPSS is left out of the comparison: its model missed the gate (above)")
            return ["def-raw", "def-heir"]
        step("HIPSS relabelling", code)
        return list(DATASETS)

    def train_offline(self, names: list[str]) -> None:
        """One offline run per dataset, keeping the policy of its best evaluation."""
        from lanro.train.cli import main as train

        b = self.budget
        options = ["--offline", "--steps", str(b.updates), "--eval-every", str(b.eval_every)]
        options += ["--eval-episodes", str(b.eval_episodes), "--batch-size", str(b.batch_size)]
        options += ["--seed", str(self.seed)]
        for name in names:
            self.heading(f"train offline on {name} ({b.updates:,} updates)")
            ratio = (
                [] if name == "def-raw" else ["--relabel-ratio", "0.25"]
            )  # a quarter of each batch relabelled
            step(
                "offline training",
                train([*options, *ratio, "--dataset", str(self.data / name), "--out", str(self.runs / name)]),
            )

    def train_online(self) -> None:
        """A short online run, to show the loop (it learns nothing at this budget)."""
        from lanro.train.cli import main as train

        self.heading("train online for one epoch (HEIR; the loop only: it learns nothing yet)")
        loop = "--epochs 1 --cycles 3 --episodes-per-worker 2 --updates-per-cycle 20 --batch-size 128"
        options = [
            "--online",
            "--mode",
            "default",
            "--hindsight",
            "heir",
            *loop.split(),
            "--eval-episodes",
            "5",
        ]
        options += [
            "--workers",
            str(self.workers),
            "--seed",
            str(self.seed),
            "--out",
            str(self.runs / "online-heir"),
        ]
        step("online training", train(options))

    def measure(self, names: list[str]) -> list[Arm]:
        """Each kept policy on fresh episodes, and the HIPSS model against the expert's words."""
        from lanro.eval.cli import main as evaluate_command

        episodes = str(self.budget.final_episodes)
        self.heading(f"measure each kept policy on {episodes} fresh episodes")
        arms = []
        for name in names:
            out = self.evals / name
            policy = ["--policy", str(self.runs / name / "checkpoints" / "best"), "--episodes", episodes]
            policy += ["--workers", str(self.workers)]
            step(
                "policy evaluation",
                evaluate_command([*policy, "--seed", str(FINAL_EVAL_SEED), "--out", str(out)]),
            )
            arms.append(arm_from_summary(*DATASETS[name], out / "summary.json"))
        if "def-hipss" in names:
            hipss = ["--hipss", str(self.runs / "hipss"), "--dataset", str(self.data / "def-raw")]
            step("HIPSS evaluation", evaluate_command([*hipss, "--out", str(self.evals / "hipss")]))
        return arms

    def compare(self, names: list[str]) -> Path | None:
        """The learning curves as a table and, with matplotlib, a figure."""
        from lanro.eval.cli import main as evaluate_command

        self.heading(
            "compare the learning curves (the trainer's evaluations; the verdict measures the kept policies)"
        )
        command = ["--compare", *(str(self.runs / name) for name in names)]
        figure = self.evals / "curves.png"
        try:
            import matplotlib  # noqa: F401

            command += ["--plot", str(figure)]
        except ImportError:
            print("   (matplotlib is not installed: no figure; pip install -e '.[plot]')")
            figure = None
        step("comparison", evaluate_command(command))
        return figure


def verdict_figure(stages: Stages, names: list[str], arms: list[Arm]) -> Path:
    """The verdict as a figure, each dataset in its colour of the learning curves (whose methods sort as
    the dataset names do)."""
    from lanro.demo.figure import plot_verdict

    colours = {DATASETS[name][0]: f"C{index}" for index, name in enumerate(sorted(names))}
    return plot_verdict(arms, stages.seed, stages.evals / "verdict.png", colours)


def artefact_lines(stages: Stages, names: list[str], figures: list[Path]) -> list[str]:
    """Where every artefact went."""
    data, runs, evals = stages.data, stages.runs, stages.evals
    datasets = ", ".join(["def-raw", "def-model", "def-model-hipss", *names[1:]])
    run_names = ", ".join([*names, *(["online-heir"] if stages.budget.smoke else [])])
    summaries = ", ".join(
        f"{name}/summary.json" for name in [*names, *(["hipss"] if "def-hipss" in names else [])]
    )
    lines = [
        f"  datasets     {data}/{datasets}   (lanro-data list --root {data})",
        f"  HIPSS model  {runs}/hipss",
        f"  runs         {runs}/{run_names}   (each: checkpoints/best and latest)",
        f"  evaluations  {evals}/{summaries}, verdict.json",
    ]
    return lines + [f"  figure       {figure}" for figure in figures]


def run_pipeline(out: Path, budget: Budget, seed: int, workers: int, overwrite: bool = False) -> list[Arm]:
    """Every stage once (in ``out``, holding its lock); prints where each artefact went and the
    verdict; returns the measured arms."""
    check_own_place(out, into=True)
    with locking.exclusive(out, "a demo"):
        fresh_directory(out, overwrite)
        return _run_stages(out, budget, seed, workers)


def _run_stages(out: Path, budget: Budget, seed: int, workers: int) -> list[Arm]:
    stages = Stages(out, budget, seed, workers)
    stages.collect()
    names = stages.relabel()
    stages.train_offline(names)
    if budget.smoke:
        stages.train_online()
    arms = stages.measure(names)
    curves = stages.compare(names)
    chance = chance_arm(budget.final_episodes, FINAL_EVAL_SEED)
    figures = [] if curves is None else [curves, verdict_figure(stages, names, [chance, *arms])]
    record = verdict_record(arms[1:], arms[0], chance, seed)
    write_file(stages.evals / "verdict.json", (json.dumps(record, indent=2) + "\n").encode())
    print(f"\nartefacts ({time.perf_counter() - stages.started:.0f} s):")
    print("\n".join(artefact_lines(stages, names, figures)))
    print(
        f"\n== verdict (seed {seed}; each policy is its run's best-evaluated checkpoint, measured on "
        f"{budget.final_episodes} episodes it was neither trained nor chosen on)"
    )
    for line in verdict(arms[1:], arms[0], chance):  # the table as it is, the sentences wrapped
        print(line if line.startswith("  ") else textwrap.fill(line, width=100))
    print(
        textwrap.fill(meaning(arms[1:], arms[0], budget.wrong_object_prob, budget.final_episodes), width=100)
    )
    if budget.smoke:
        print(
            "--quick is a smoke run: its numbers mean nothing. lanro-demo without it measures the comparison."
        )
    return arms
