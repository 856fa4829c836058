"""Collection speed: writing overhead, our writer against LeRobot's, two workers against one.

    .venv/bin/python benchmarks/collect_speed.py [--episodes 200] [--mode colorshape]

1. Raw env steps/s of the noisy expert (env.step + policy.act, nothing recorded) against a full
   ``collect()`` of the same episodes with one worker: the share of collection time spent recording,
   saving shards and writing the dataset.
2. The same in-memory episodes written by our DatasetWriter and by LeRobot's own writer
   (``LeRobotDataset.create`` / ``add_frame`` / ``save_episode`` / ``finalize``, lerobot 0.4.4).
3. ``collect()`` with two worker processes against one (same dataset fingerprint).
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from lanro.collect.collector import EpisodeSource, collect
from lanro.collect.config import CollectConfig
from lanro.datasets import schema as s
from lanro.datasets.reader import LanroDataset
from lanro.datasets.writer import DatasetWriter
from lanro.runtime.rollout import POLICY_SEED_OFFSET
from lanro.runtime.seeds import episode_seed


def raw_steps(config: CollectConfig) -> tuple[int, float]:
    """Steps and seconds of the bare env + policy loop over the collection's episodes."""
    source = EpisodeSource(config)
    env, policy = source.env, source.policy
    steps, start = 0, time.perf_counter()
    for index in range(config.episodes):
        seed = episode_seed(config.seed, index)
        obs, _ = env.reset(seed=seed)
        policy.reset(obs, seed=seed + POLICY_SEED_OFFSET)
        done = False
        while not done:
            obs, _, terminated, truncated, _ = env.step(policy.act(obs))
            done = terminated or truncated
            steps += 1
    seconds = time.perf_counter() - start
    source.close()
    return steps, seconds


def lerobot_write(dataset: LanroDataset, root: Path) -> float:
    """Seconds LeRobot's writer takes for every frame of ``dataset``."""
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    from lanro.datasets.lerobot_compat import import_lerobot_dataset

    module = import_lerobot_dataset()
    features = {
        k: {**v, "shape": tuple(v["shape"])}
        for k, v in dataset.features.items()
        if k not in s.DEFAULT_FEATURES
    }
    columns = {name: dataset.column(name) for name in features}
    frames_per_episode = [
        [
            {
                **{
                    name: np.asarray(columns[name][i], dtype=f["dtype"]).reshape(f["shape"])
                    for name, f in features.items()
                },
                "task": dataset.tasks[int(dataset.column("task_index")[i])],
            }
            for i in range(dataset.episode_bounds[e], dataset.episode_bounds[e + 1])
        ]
        for e in range(dataset.num_episodes)
    ]
    start = time.perf_counter()
    writer = module.LeRobotDataset.create(
        repo_id="local/bench",
        fps=s.FPS,
        root=root,
        features=features,
        robot_type=s.ROBOT_TYPE,
        use_videos=False,
    )
    for frames in frames_per_episode:
        for frame in frames:
            writer.add_frame(frame)
        writer.save_episode()
    writer.finalize()
    return time.perf_counter() - start


def main() -> None:
    """Run the three comparisons and print the ratios."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--mode", default="colorshape")
    args = parser.parse_args()
    os.environ.setdefault("HF_HOME", tempfile.mkdtemp(prefix="lanro-bench-hf-"))
    os.environ.setdefault("HF_DATASETS_DISABLE_PROGRESS_BARS", "1")  # LeRobot's per-episode map bars
    config = CollectConfig(
        mode=args.mode, episodes=args.episodes, policy="noisy-expert", seed=0, hindsight_prob=1.0
    )
    work = Path(tempfile.mkdtemp(prefix="lanro-bench-"))
    try:
        steps, raw_s = raw_steps(config)
        start = time.perf_counter()
        one = collect(config, work / "one", workers=1)
        one_s = time.perf_counter() - start
        print(
            f"1. raw env + policy: {steps / raw_s:,.0f} steps/s; collect (1 worker): "
            f"{one.frames / one_s:,.0f} frames/s; recording and writing take {1 - raw_s / one_s:.1%} "
            "of collection time (target <= 10%)"
        )

        dataset = LanroDataset(work / "one")
        records = [dataset.episode(i) for i in range(dataset.num_episodes)]
        start = time.perf_counter()
        with DatasetWriter(work / "ours", dataset.shapes, {"content": dataset.content}) as writer:
            for record in records:
                writer.add(record)
            writer.close()
        ours_s = time.perf_counter() - start
        theirs_s = lerobot_write(dataset, work / "lerobot")
        print(
            f"2. writer on {dataset.num_frames} frames: ours {dataset.num_frames / ours_s:,.0f} frames/s, "
            f"LeRobot {dataset.num_frames / theirs_s:,.0f} frames/s: {theirs_s / ours_s:.1f}x faster "
            "(target >= 10x)"
        )

        start = time.perf_counter()
        two = collect(config, work / "two", workers=2)
        two_s = time.perf_counter() - start
        assert two.fingerprint == one.fingerprint, "1 and 2 workers must write the same dataset"
        print(
            f"3. collect: 1 worker {one_s:.1f} s, 2 workers {two_s:.1f} s: {one_s / two_s:.2f}x "
            f"(target >= 1.7x), same fingerprint {one.fingerprint}"
        )
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
