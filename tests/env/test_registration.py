"""The environment ids are registered by ``import lanro`` and by gymnasium's ``module:id`` form, the way
gymnasium users make third-party environments, without loading PyBullet until an environment is made."""

from __future__ import annotations

import subprocess
import sys

import pytest

from lanro.env.registration import ENV_IDS, GENERIC_ID


def _python(code: str) -> str:
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    return result.stdout.strip()


def test_importing_the_package_registers_every_id_without_loading_pybullet():
    out = _python(
        "import sys, gymnasium as gym, lanro\n"
        f"ids = {sorted([*ENV_IDS, GENERIC_ID])!r}\n"
        "print(all(i in gym.registry for i in ids), 'pybullet' in sys.modules)"
    )
    assert out == "True False"


@pytest.mark.parametrize("env_id", ["PandaNLReach2ColorShapeHI-v0", "PandaNLReach2-v0"])
def test_gymnasium_makes_the_environment_from_the_module_form(env_id):
    out = _python(
        "import gymnasium as gym\n"
        f"env = gym.make('lanro:{env_id}')\n"
        "obs, info = env.reset(seed=0)\n"
        "print(sorted(obs), env.unwrapped.mode.value)\n"
        "env.close()"
    )
    expected = "colorshape" if "ColorShape" in env_id else "default"
    assert out == f"['instruction', 'observation'] {expected}"
