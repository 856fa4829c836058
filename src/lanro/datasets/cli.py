"""``lanro-data``: list, inspect, validate, export and merge the datasets of a shared data root."""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path

from lanro.commands import LanroArgumentParser, run_command
from lanro.datasets import schema as s
from lanro.datasets.errors import DatasetError
from lanro.datasets.paths import DEFAULT_ROOT, ROOT_VARIABLE, data_root, dataset_output, resolve
from lanro.datasets.reader import LanroDataset
from lanro.ownership import check_own_place, check_separate

PROG = "lanro-data"


def scan(root: Path) -> list[LanroDataset]:
    """Every valid dataset directly under ``root`` (damaged ones are reported on stderr)."""
    found = []
    for path in (
        sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith("."))
        if root.is_dir()
        else []
    ):
        if not (path / "meta" / "lanro.json").is_file():
            continue
        try:
            found.append(LanroDataset(path))
        except DatasetError as error:
            print(f"lanro-data: skipping {path}: {error}", file=sys.stderr)
    return found


def lineage(dataset: LanroDataset, by_fingerprint: dict[str, str]) -> str:
    """How a dataset came about, naming its parents found in the same root."""
    source, parents = dataset.source, dataset.parents
    if not parents:
        return f"collected ({source.get('policy', '?')}, seed {source.get('seed', '?')})"
    names = [
        by_fingerprint.get(p["fingerprint"], f"{p['name']} [{p['fingerprint']}, not here]") for p in parents
    ]
    return f"{source.get('kind', 'derived')} of {', '.join(names)}"


def cmd_list(args: argparse.Namespace) -> int:
    """Print the datasets under the data root with their lineage."""
    root = data_root(args.root)
    if not root.is_dir():
        what = "is a file" if root.exists() else "does not exist"
        raise DatasetError(f"the data root {root} {what}: give a directory with --root or ${ROOT_VARIABLE}")
    datasets = scan(root)
    if not datasets:
        print(f"no datasets under {root} (set --root or ${ROOT_VARIABLE})")
        return 0
    by_fingerprint = {d.fingerprint: d.name for d in datasets}
    print(
        f"{'name':<24} {'mode':<11} {'episodes':>8} {'frames':>9} {'success':>8} {'fingerprint':<17} lineage"
    )
    for d in datasets:
        success = d.rates()["success"]
        print(
            f"{d.name:<24} {d.environment.mode:<11} {d.num_episodes:>8} {d.num_frames:>9} {success:>8.1%} "
            f"{d.fingerprint:<17} {lineage(d, by_fingerprint)}"
        )
    return 0


def summary(dataset: LanroDataset) -> dict:
    """The facts ``info`` prints; rates are over the original (collected) episodes."""
    facts = dataset.episodes
    original = facts["method"] == s.ORIGINAL
    rates = dataset.rates()
    histogram = Counter(dataset.episode_instructions())
    relabelled = {
        method: {
            "episodes": int((facts["method"] == method).sum()),
            "transitions": int(facts["length"][facts["method"] == method].sum()),
        }
        for method in s.METHODS[1:]
        if (facts["method"] == method).any()
    }
    return {
        "path": str(dataset.path),
        "fingerprint": dataset.fingerprint,
        "env_id": dataset.environment.env_id,
        "mode": dataset.environment.mode,
        "source": dataset.source,
        "parents": dataset.parents,
        "episodes": dataset.num_episodes,
        "frames": dataset.num_frames,
        "original_episodes": int(original.sum()),
        "relabelled": relabelled,
        "success_rate": rates["success"],
        "expert_signal_rate": rates["expert_signal"],
        "wrong_contact_rate": rates["wrong_contact"],
        "cameras": [name for name, _, _ in dataset.shapes.images],
        "vocabulary": dataset.vocabulary,
        "instructions": dict(sorted(histogram.items(), key=lambda kv: (-kv[1], kv[0]))),
    }


def cmd_info(args: argparse.Namespace) -> int:
    """Print a dataset's summary and instruction histogram."""
    info = summary(LanroDataset(resolve(args.dataset, data_root(args.root))))
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    print(f"{info['path']}  [{info['fingerprint']}]")
    print(f"  environment  {info['env_id']} (mode {info['mode']})")
    print(f"  source       {json.dumps(info['source'])}")
    if info["parents"]:
        print(
            f"  parents      {', '.join(p['name'] + ' [' + p['fingerprint'] + ']' for p in info['parents'])}"
        )
    print(f"  episodes     {info['episodes']}  frames {info['frames']}")
    for method, counts in info["relabelled"].items():
        print(
            f"  relabelled   {counts['episodes']} episodes ({counts['transitions']} transitions) "
            f"by {method}, after the {info['original_episodes']} original episodes"
        )
    print(f"  success      {info['success_rate']:.1%} at the final step")
    print(
        f"  expert signal in {info['expert_signal_rate']:.1%} of episodes "
        f"(wrong-object contact in {info['wrong_contact_rate']:.1%})"
    )
    if info["cameras"]:
        print(f"  cameras      {', '.join(info['cameras'])}")
    print(f"  instructions ({len(info['instructions'])} distinct):")
    top = max(info["instructions"].values())
    for sentence, count in info["instructions"].items():
        print(f"    {sentence:<30} {count:>6}  {'#' * max(1, round(30 * count / top))}")
    return 0


def cmd_validate(args: argparse.Namespace) -> int:
    """Check the format and content fingerprint, and load with LeRobot when it is installed."""
    path = resolve(args.dataset, data_root(args.root))
    dataset = LanroDataset(path)
    recomputed = dataset.recompute_fingerprint()
    if recomputed != dataset.fingerprint:
        raise DatasetError(
            f"{path}: content fingerprint {recomputed} differs from the recorded "
            f"{dataset.fingerprint}: the data was modified or damaged"
        )
    print(f"{path}: format ok, {dataset.num_episodes} episodes, fingerprint {dataset.fingerprint} verified")
    if args.no_lerobot:
        return 0
    from lanro.datasets.lerobot_compat import import_lerobot_dataset, load_lerobot

    if import_lerobot_dataset() is None:
        print("  lerobot is not installed: LeRobotDataset check skipped")
        return 0
    theirs = load_lerobot(path)
    if len(theirs) != dataset.num_frames or theirs.num_episodes != dataset.num_episodes:
        raise DatasetError(
            f"{path}: LeRobotDataset sees {len(theirs)} frames / {theirs.num_episodes} episodes"
        )
    first, last = theirs[0], theirs[len(theirs) - 1]
    if first["task"] != dataset.episode(0).instruction or int(last["index"]) != dataset.num_frames - 1:
        raise DatasetError(f"{path}: LeRobotDataset reads different frames than this toolkit")
    print(f"  LeRobotDataset loads it: {len(theirs)} frames, {theirs.num_episodes} episodes")
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    """Export to another format (Minari HDF5)."""
    from lanro.datasets.export_minari import export_minari

    dataset = LanroDataset(resolve(args.dataset, data_root(args.root)))
    check_separate(Path(args.out), [dataset.path])
    check_own_place(Path(args.out), into=True)
    dataset_id = args.dataset_id or f"lanro/{dataset.name}-v0"
    target = export_minari(dataset, Path(args.out), dataset_id)
    print(
        f"exported {dataset.num_episodes} episodes to {target} (minari.load_dataset({dataset_id!r}) "
        f"with MINARI_DATASETS_PATH={args.out})"
    )
    return 0


def cmd_merge(args: argparse.Namespace) -> int:
    """Merge several datasets into a new one."""
    from lanro.datasets.merge import merge

    root = data_root(args.root)
    datasets = [LanroDataset(resolve(name, root)) for name in args.datasets]
    args.out = str(dataset_output(args.out, root))
    check_separate(Path(args.out), [d.path for d in datasets])
    check_own_place(Path(args.out))
    out = merge(datasets, args.out, overwrite=args.overwrite)
    merged = LanroDataset(out)
    print(
        f"merged {len(datasets)} datasets into {out}: {merged.num_episodes} episodes, "
        f"fingerprint {merged.fingerprint}"
    )
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The command-line interface."""
    parser = LanroArgumentParser(prog=PROG, description="Manage LANRO datasets in a shared data root.")
    root_help = f"shared data root (default ${ROOT_VARIABLE} or ./{DEFAULT_ROOT})"
    parser.add_argument("--root", help=root_help)
    common = LanroArgumentParser(add_help=False)  # --root is accepted after the sub-command too
    common.add_argument("--root", default=argparse.SUPPRESS, help=root_help)
    commands = parser.add_subparsers(dest="command", required=True)

    def add(name: str, help_text: str) -> argparse.ArgumentParser:
        return commands.add_parser(name, help=help_text, parents=[common])

    add("list", "datasets under the data root with their lineage").set_defaults(run=cmd_list)
    info = add("info", "summary and instruction histogram")
    info.add_argument("dataset", help="path, or name under the data root")
    info.add_argument("--json", action="store_true", help="machine-readable output")
    info.set_defaults(run=cmd_info)
    validate = add("validate", "check format, fingerprint and LeRobot loading")
    validate.add_argument("dataset")
    validate.add_argument("--no-lerobot", action="store_true", help="skip the LeRobotDataset check")
    validate.set_defaults(run=cmd_validate)
    export = add("export", "export to another format")
    export.add_argument("dataset")
    export.add_argument("--format", choices=["minari"], default="minari")
    export.add_argument("--out", required=True, help="Minari datasets root (MINARI_DATASETS_PATH)")
    export.add_argument("--dataset-id", help="Minari id, default lanro/<name>-v0")
    export.set_defaults(run=cmd_export)
    merge = add("merge", "merge datasets collected separately")
    merge.add_argument("datasets", nargs="+")
    merge.add_argument(
        "--out", required=True, help="dataset to create: a name (under the data root) or a path"
    )
    merge.add_argument("--overwrite", action="store_true")
    merge.set_defaults(run=cmd_merge)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``lanro-data``."""
    args = build_parser().parse_args(argv)
    return run_command(PROG, lambda: args.run(args), (DatasetError,), lambda: interrupted(args))


def interrupted(args: argparse.Namespace) -> str:
    """What a stopped sub-command left."""
    if args.command in ("merge", "export"):
        return f"nothing was written to {args.out}: rerun the command"
    return "nothing was changed"


if __name__ == "__main__":
    raise SystemExit(main())
