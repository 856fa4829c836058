"""Gymnasium ids: the paper's PandaNLReach2{,Color,Shape,ColorShape}{,HI}-v0 and a generic LanroNLReach-v0."""

from __future__ import annotations

import gymnasium as gym

from lanro.env.modes import Mode

ENTRY_POINT = "lanro.env.core:LanroEnv"
PAPER_HINDSIGHT_PROB = 0.25
GENERIC_ID = "LanroNLReach-v0"


def paper_env_id(mode: Mode, hindsight: bool) -> str:
    """The paper's id for a mode, e.g. ``PandaNLReach2ColorShapeHI-v0``."""
    return f"PandaNLReach2{mode.title}{'HI' if hindsight else ''}-v0"


ENV_IDS: dict[str, dict] = {
    paper_env_id(mode, hi): {"mode": mode.value, "hindsight_prob": PAPER_HINDSIGHT_PROB if hi else 0.0}
    for mode in Mode
    for hi in (False, True)
}


def register_envs() -> None:
    """Register every id with gymnasium (idempotent). Keyword arguments given to ``make`` override."""
    for env_id, kwargs in {**ENV_IDS, GENERIC_ID: {}}.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=ENTRY_POINT, kwargs=kwargs)
