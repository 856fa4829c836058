"""The LANRO simulation: a PyBullet Panda, coloured objects and synthetic instructions.

The environment ids are registered with gymnasium when the ``lanro`` package is imported. The names
below load lazily, so ``import lanro`` does not load PyBullet.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "ENV_IDS": "lanro.env.registration",
    "register_envs": "lanro.env.registration",
    "Language": "lanro.env.language",
    "LanroEnv": "lanro.env.core",
    "Mode": "lanro.env.modes",
    "ObservationLayout": "lanro.env.layout",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    """Load ``LanroEnv``, ``Language``... from their modules on first use."""
    if name not in _EXPORTS:
        raise AttributeError(f"module 'lanro.env' has no attribute {name!r}")
    return getattr(importlib.import_module(_EXPORTS[name]), name)
