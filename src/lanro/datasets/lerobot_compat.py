"""Optional bridge to Hugging Face LeRobot (0.4.4): load a dataset directory with ``LeRobotDataset``.

LeRobot is not a dependency of the toolkit; this module is used by ``lanro-data validate`` and the
tests when it is installed. Loading is always local and offline.
"""

from __future__ import annotations

import importlib
import os
import sys
from pathlib import Path
from types import ModuleType
from typing import Any


def _import_torchvision() -> None:
    """Import torchvision; the PyPI 0.28.0 wheel next to the CPU torch 2.13.0 fails in its fake-kernel
    registrations (``operator torchvision::nms does not exist``), which only torch.compile uses, so
    those registrations are skipped while it is imported."""
    if "torchvision" in sys.modules:
        return
    import torch.library

    original = torch.library.register_fake

    def skip_registration(op, fn=None, /, *args, **kwargs):
        return fn if fn is not None else (lambda function: function)

    torch.library.register_fake = skip_registration
    try:
        importlib.import_module("torchvision")
    finally:
        torch.library.register_fake = original


def import_lerobot_dataset() -> ModuleType | None:
    """``lerobot.datasets.lerobot_dataset``, or None when lerobot is not installed."""
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    try:
        importlib.import_module("lerobot")
    except ImportError:
        return None
    _import_torchvision()
    return importlib.import_module("lerobot.datasets.lerobot_dataset")


def load_lerobot(path: str | Path, repo_id: str | None = None) -> Any:
    """Open ``path`` with the real ``LeRobotDataset`` (raises ImportError when lerobot is missing)."""
    module = import_lerobot_dataset()
    if module is None:
        raise ImportError("lerobot is not installed: pip install --no-deps lerobot==0.4.4 (see README)")
    path = Path(path)
    # our datasets hold no videos: naming the decoder skips lerobot's search for torchcodec, and its
    # warning that a user cannot act on
    return module.LeRobotDataset(repo_id or f"local/{path.name}", root=path, video_backend="pyav")
