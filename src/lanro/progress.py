"""Progress bars shared by the command-line tools (switched off with ``LANRO_NO_PROGRESS=1``)."""

from __future__ import annotations

import os

from tqdm import tqdm

from lanro.stopping import check_stop


class StoppingBar(tqdm):
    """A progress bar whose every step also checks for a Ctrl-C or SIGTERM a library swallowed."""

    def update(self, n: float | None = 1) -> bool | None:
        """Advance by ``n``, after :func:`lanro.stopping.check_stop`."""
        check_stop()
        return super().update(n)


def progress_disabled() -> bool:
    """Whether progress bars are switched off."""
    return os.environ.get("LANRO_NO_PROGRESS") == "1"


def progress_bar(total: int, unit: str, desc: str) -> tqdm:
    """A tqdm bar sized to the terminal."""
    return StoppingBar(total=total, unit=unit, desc=desc, dynamic_ncols=True, disable=progress_disabled())
