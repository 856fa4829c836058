"""Random-action steps of lanro-gym's NLReach ids; run with the peer venv's python, prints one JSON line.

Usage: python lanro_gym_steps.py --steps N --seed S
Times N steps per id (random actions, reset inside the timed loop whenever an episode ends) after an
untimed make + reset(seed). pybullet's C-level banners are sent to stderr so stdout stays JSON.
"""

import os

for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import argparse
import json
import sys
import time

IDS = ("PandaNLReach2-v0", "PandaNLReach2Color-v0", "PandaNLReach2Shape-v0", "PandaNLReach2ColorShape-v0")


def main() -> None:
    """Measure every id and print {"id": {"steps", "wall_s", "cpu_s"}} as JSON."""
    parser = argparse.ArgumentParser()
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    stdout = os.dup(1)
    os.dup2(2, 1)
    import gymnasium as gym
    import lanro_gym  # noqa: F401  (registers the ids)

    results = {}
    for env_id in IDS:
        env = gym.make(env_id)
        env.reset(seed=args.seed)
        env.action_space.seed(args.seed)
        wall, cpu = time.perf_counter(), time.process_time()
        for _ in range(args.steps):
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            if terminated or truncated:
                env.reset()
        results[env_id] = {
            "steps": args.steps,
            "wall_s": time.perf_counter() - wall,
            "cpu_s": time.process_time() - cpu,
        }
        env.close()
    sys.stdout.flush()
    os.dup2(stdout, 1)
    print(json.dumps(results), flush=True)


if __name__ == "__main__":
    main()
