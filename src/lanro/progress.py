"""Progress bars shared by the command-line tools (switched off with ``LANRO_NO_PROGRESS=1``)."""

from __future__ import annotations

import os

from tqdm import tqdm


def progress_disabled() -> bool:
    """Whether progress bars are switched off."""
    return os.environ.get("LANRO_NO_PROGRESS") == "1"


def progress_bar(total: int, unit: str, desc: str) -> tqdm:
    """A tqdm bar sized to the terminal."""
    return tqdm(total=total, unit=unit, desc=desc, dynamic_ncols=True, disable=progress_disabled())
