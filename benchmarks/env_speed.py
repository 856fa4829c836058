"""Environment speed: our NLReach against lanro-gym 0.2.1, and our step against its physics + IK floor.

    .venv/bin/python benchmarks/env_speed.py [--steps 3000] [--seed 0] [--peer-venv .bench-venv/lanro-gym]

For each mode it times random-action steps (resets included, one process, wall and CPU time) of
``gymnasium.make("PandaNLReach2<Mode>-v0")``, then replays the same episodes with nothing but the IK
call and the 20 physics substeps on the same motor targets (the floor). lanro-gym needs gymnasium < 1.0,
so it runs in a scratch virtual environment that this script creates on first use (``--no-peer`` skips it).
Prints ours, theirs, the ratio, the floor and our overhead on top of it.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import lanro.env  # noqa: F401  (registers the ids)
from lanro.env import Mode
from lanro.env.registration import paper_env_id
from lanro.env.robot import EE_STEP

ROOT = Path(__file__).resolve().parent
PEER_SCRIPT = ROOT / "peers" / "lanro_gym_steps.py"
PEER_PACKAGES = ["lanro-gym==0.2.1", "gymnasium==0.29.1", "pybullet==3.2.7", "numpy<2.5"]


def random_actions(steps: int, seed: int) -> np.ndarray:
    """The action sequence every measurement of one mode uses."""
    return np.random.default_rng(seed).uniform(-1.0, 1.0, size=(steps, 3)).astype(np.float32)


def time_env(env_id: str, actions: np.ndarray, seed: int) -> dict:
    """Time ``len(actions)`` steps of the registered env, resetting whenever an episode ends."""
    env = gym.make(env_id)
    env.reset(seed=seed)
    wall, cpu = time.perf_counter(), time.process_time()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    result = {"wall_s": time.perf_counter() - wall, "cpu_s": time.process_time() - cpu}
    env.close()
    return result


def time_floor(env_id: str, actions: np.ndarray, seed: int) -> dict:
    """Replay the same episodes timing only the IK call and the 20 physics substeps.

    The targets are computed exactly as the env computes them, so the trajectory is the same; the
    observation, contact and success work of the env step is left out (untimed EE read only).
    """
    env = gym.make(env_id).unwrapped
    robot, sim = env.robot, env.sim
    env.reset(seed=seed)
    scratch = np.zeros(env.layout.size, dtype=np.float32)
    ik_s = physics_s = 0.0
    for step, action in enumerate(actions, start=1):
        target = robot.ee_position + EE_STEP * np.clip(action.astype(np.float64), -1.0, 1.0)
        start = time.perf_counter()
        joints = list(robot.inverse_kinematics(target))
        middle = time.perf_counter()
        joints[7:9] = (0.0, 0.0)
        robot.command_joints(joints)
        sim.step()
        ik_s += middle - start
        physics_s += time.perf_counter() - middle
        robot.observe(scratch)  # untimed: refreshes the EE position the next target is relative to
        if step % env.max_episode_steps == 0:
            env.reset()
    env.close()
    return {"ik_s": ik_s, "physics_s": physics_s}


def peer_python(venv: Path) -> Path:
    """The scratch venv's python, creating the venv with lanro-gym 0.2.1 when it does not exist yet."""
    python = venv / "bin" / "python"
    if not python.exists():
        print(f"creating {venv} with {' '.join(PEER_PACKAGES)} (once) ...", file=sys.stderr)
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
        subprocess.run([str(python), "-m", "pip", "install", "-q", *PEER_PACKAGES], check=True)
    return python


def time_peer(venv: Path, steps: int, seed: int) -> dict:
    """Run lanro-gym's measurement in its own venv and return its JSON."""
    env = {**os.environ, "PYTHONPATH": ""}
    out = subprocess.run(
        [str(peer_python(venv)), str(PEER_SCRIPT), "--steps", str(steps), "--seed", str(seed)],
        check=True,
        capture_output=True,
        text=True,
        env=env,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    """Measure and print the comparison table."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--steps", type=int, default=3000, help="steps per mode (default 3000)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--peer-venv", type=Path, default=Path(".bench-venv/lanro-gym"))
    parser.add_argument("--repeats", type=int, default=3, help="keep the best of this many runs (default 3)")
    parser.add_argument("--no-peer", action="store_true", help="skip lanro-gym")
    args = parser.parse_args()

    peer_runs = (
        []
        if args.no_peer
        else [time_peer(args.peer_venv, args.steps, args.seed) for _ in range(args.repeats)]
    )
    peer = (
        {k: {f: min(r[k][f] for r in peer_runs) for f in peer_runs[0][k]} for k in peer_runs[0]}
        if peer_runs
        else {}
    )
    header = (
        f"{'mode':<11} {'ours/s':>8} {'cpu/s':>8} {'lanro-gym/s':>12} {'ratio':>6} "
        f"{'physics/s':>10} {'IK/s':>8} {'floor/s':>8} {'overhead':>9}"
    )
    print(
        f"steps per mode: {args.steps}, best of {args.repeats} (overhead: median of paired runs), "
        "random actions, resets included, one process"
    )
    print(header)
    ratios = []
    for mode in Mode:
        env_id = paper_env_id(mode, hindsight=False)
        actions = random_actions(args.steps, args.seed)
        # Ours and the floor alternate, so slow phases of a noisy machine hit both alike.
        pairs = [
            (time_env(env_id, actions, args.seed), time_floor(env_id, actions, args.seed))
            for _ in range(args.repeats)
        ]
        ours = {k: min(p[0][k] for p in pairs) for k in pairs[0][0]}
        floor = {k: min(p[1][k] for p in pairs) for k in pairs[0][1]}
        ours_rate = args.steps / ours["wall_s"]
        floor_s = floor["ik_s"] + floor["physics_s"]
        overhead = float(np.median([o["wall_s"] / (f["ik_s"] + f["physics_s"]) - 1.0 for o, f in pairs]))
        theirs = peer.get(env_id)
        theirs_rate = theirs["steps"] / theirs["wall_s"] if theirs else float("nan")
        ratio = ours_rate / theirs_rate
        ratios.append(ratio)
        cpu_rate = args.steps / ours["cpu_s"]
        print(
            f"{mode.value:<11} {ours_rate:8.0f} {cpu_rate:8.0f} {theirs_rate:12.0f} {ratio:6.2f} "
            f"{args.steps / floor['physics_s']:10.0f} {args.steps / floor['ik_s']:8.0f} "
            f"{args.steps / floor_s:8.0f} {overhead:9.1%}"
        )
    if peer:
        print(f"minimum ratio ours / lanro-gym: {min(ratios):.2f}")


if __name__ == "__main__":
    main()
