"""The README's demo: the whole pipeline on a small budget, through the same commands users run.

collect -> relabel with HEIR and HIPSS -> train offline on each and briefly online -> evaluate ->
compare and plot. ``--expert`` instead rolls out the scripted expert in every mode.
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path

from lanro.commands import LanroArgumentParser, int_at_least, positive_int, seed_value
from lanro.env import LanroEnv, Mode
from lanro.env.policies import make_policy


def run_expert(mode: Mode, episodes: int, seed: int) -> tuple[int, int]:
    """Roll out the scripted expert for ``episodes`` seeded episodes; return (successes, signals)."""
    env = LanroEnv(mode=mode, hindsight_prob=0.25)
    policy = make_policy("expert", env.layout, env.language)
    successes = 0
    for episode in range(episodes):
        obs, info = env.reset(seed=seed + episode)
        policy.reset(obs)
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(policy.act(obs))
            done = terminated or truncated
        successes += bool(info["is_success"])
        mark = "success" if info["is_success"] else "failure"
        print(f"  {mode.value:<10} episode {episode}: {env.instruction!r:<30} -> {mark} at step 50")
    env.close()
    return successes, episodes


MARKER = ".lanro-demo"


def step(title: str, code: int) -> None:
    """Stop the demo when a stage fails."""
    if code != 0:
        raise SystemExit(f"lanro-demo: {title} failed (exit code {code})")


def run_pipeline(out: Path, episodes: int, workers: int) -> int:
    """Every stage once, small; prints where each artefact went."""
    from lanro.collect.cli import main as collect
    from lanro.eval.cli import main as evaluate
    from lanro.relabel.cli import main as relabel
    from lanro.train.cli import main as train

    if out.exists():
        if not (out / MARKER).is_file():
            raise SystemExit(f"lanro-demo: {out} exists and was not made by lanro-demo: choose another --out")
        shutil.rmtree(out)
    out.mkdir(parents=True)
    (out / MARKER).touch()
    data, runs, evals = out / "data", out / "runs", out / "evals"
    start = time.perf_counter()
    print(f"== 1. collect {episodes} noisy-expert Default episodes with every expert signal")
    step(
        "collect",
        collect(
            [
                "--mode",
                "default",
                "--episodes",
                str(episodes),
                "--policy",
                "noisy-expert",
                "--hindsight",
                "--seed",
                "0",
                "--workers",
                str(workers),
                "--out",
                str(data / "def-noisy"),
            ]
        ),
    )
    print("== 2. relabel with HEIR (the expert's words) and HIPSS (a model trained on the successes)")
    step(
        "HEIR", relabel(["--with", "heir", "--in", str(data / "def-noisy"), "--out", str(data / "def-heir")])
    )
    step(
        "HIPSS",
        relabel(
            [
                "--with",
                "hipss",
                "--in",
                str(data / "def-noisy"),
                "--out",
                str(data / "def-hipss"),
                "--save-model",
                str(runs / "hipss-def"),
                "--epochs",
                "100",
            ]
        ),
    )
    offline = [
        "--offline",
        "--steps",
        "1500",
        "--eval-every",
        "500",
        "--eval-episodes",
        "10",
        "--batch-size",
        "256",
    ]
    for name in ("def-noisy", "def-heir", "def-hipss"):
        print(f"== 3. train offline on {name}")
        step(
            "offline training",
            train([*offline, "--dataset", str(data / name), "--out", str(runs / f"offline-{name}")]),
        )
    print("== 4. train online briefly (HEIR, starting from the collected data)")
    step(
        "online training",
        train(
            [
                "--online",
                "--mode",
                "default",
                "--hindsight",
                "heir",
                "--prefill",
                str(data / "def-noisy"),
                "--epochs",
                "2",
                "--cycles",
                "5",
                "--episodes-per-worker",
                "2",
                "--updates-per-cycle",
                "30",
                "--batch-size",
                "256",
                "--eval-episodes",
                "10",
                "--workers",
                str(workers),
                "--out",
                str(runs / "online-heir"),
            ]
        ),
    )
    print("== 5. evaluate the offline HIPSS policy and the HIPSS model")
    step(
        "policy evaluation",
        evaluate(
            [
                "--policy",
                str(runs / "offline-def-hipss"),
                "--episodes",
                "20",
                "--out",
                str(evals / "offline-def-hipss"),
            ]
        ),
    )
    step(
        "HIPSS evaluation",
        evaluate(
            [
                "--hipss",
                str(runs / "hipss-def"),
                "--dataset",
                str(data / "def-noisy"),
                "--out",
                str(evals / "hipss-def"),
            ]
        ),
    )
    print("== 6. compare the runs")
    compare = [
        "--compare",
        *(str(runs / f"offline-{n}") for n in ("def-noisy", "def-heir", "def-hipss")),
        str(runs / "online-heir"),
    ]
    try:
        import matplotlib  # noqa: F401

        compare += ["--plot", str(evals / "curves.png")]
    except ImportError:
        print("   (matplotlib is not installed: no figure; pip install -e '.[plot]')")
    step("comparison", evaluate(compare))
    print(f"\nartefacts ({time.perf_counter() - start:.0f} s):")
    print(f"  datasets     {data}/def-noisy, def-heir, def-hipss   (lanro-data list --root {data})")
    print(f"  HIPSS model  {runs}/hipss-def")
    print(f"  runs         {runs}/offline-def-noisy, offline-def-heir, offline-def-hipss, online-heir")
    print(f"  evaluations  {evals}/offline-def-hipss/summary.json, {evals}/hipss-def/summary.json")
    if (evals / "curves.png").is_file():
        print(f"  figure       {evals}/curves.png")
    return 0


def build_parser() -> LanroArgumentParser:
    """``lanro-demo``'s arguments."""
    parser = LanroArgumentParser(
        prog="lanro-demo",
        description="Run the whole LANRO pipeline on a small budget (collect, relabel with HEIR and HIPSS, "
        "train offline and online, evaluate, plot), or with --expert the scripted expert in every mode.",
    )
    parser.add_argument("--expert", action="store_true", help="only roll out the scripted expert per mode")
    parser.add_argument("--out", type=Path, default=Path("demo-out"), help="where the pipeline writes")
    parser.add_argument(
        "--pipeline-episodes", type=int_at_least(20), default=300, help="episodes the pipeline collects"
    )
    parser.add_argument(
        "--workers", type=positive_int, default=2, help="worker processes for collection and rollouts"
    )
    parser.add_argument(
        "--episodes", type=positive_int, default=3, help="with --expert: episodes per mode (default 3)"
    )
    parser.add_argument("--seed", type=seed_value, default=0, help="seed of the first episode (default 0)")
    parser.add_argument(
        "--mode", choices=[m.value for m in Mode], action="append", help="mode(s) to run (default: all four)"
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``lanro-demo``."""
    args = build_parser().parse_args(argv)
    if not args.expert:
        return run_pipeline(args.out, args.pipeline_episodes, args.workers)
    modes = [Mode(m) for m in args.mode] if args.mode else list(Mode)
    start = time.perf_counter()
    total = wins = 0
    for mode in modes:
        won, ran = run_expert(mode, args.episodes, args.seed)
        wins, total = wins + won, total + ran
    print(f"expert success at the final step: {wins}/{total} episodes ({time.perf_counter() - start:.1f} s)")
    return 0 if wins > 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
