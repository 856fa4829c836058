"""A training run's directory: resolved config, metrics as JSON lines, checkpoints.

runs/<name>/config.json            what was asked, fully resolved
runs/<name>/metrics.jsonl          one JSON object per evaluation
runs/<name>/checkpoints/latest/    the newest checkpoint (weights, optimisers, counters)
runs/<name>/tensorboard/           with --tensorboard
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable
from pathlib import Path

from lanro.atomic import write_directory

CONFIG_FILE, METRICS_FILE, CHECKPOINTS = "config.json", "metrics.jsonl", "checkpoints"


class RunError(ValueError):
    """A run directory cannot be created or resumed as asked."""


class RunDirectory:
    """Create a new run directory or open an existing one to resume."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._tensorboard = None

    @classmethod
    def create(cls, path: str | Path, config: dict, overwrite: bool = False) -> RunDirectory:
        """A fresh run; refuses an existing directory unless ``overwrite``."""
        run = cls(path)
        if run.path.exists():
            if not overwrite:
                raise RunError(
                    f"{run.path} already exists: continue it with lanro-train --resume {run.path}, "
                    "choose another --out, or pass --overwrite"
                )
            shutil.rmtree(run.path)
        run.path.mkdir(parents=True)
        run._write_json(run.path / CONFIG_FILE, config)
        (run.path / METRICS_FILE).touch()
        return run

    @classmethod
    def open(cls, path: str | Path) -> RunDirectory:
        """An existing run, for ``--resume``."""
        run = cls(path)
        if not (run.path / CONFIG_FILE).is_file():
            raise RunError(
                f"{run.path} is not a run directory (no {CONFIG_FILE}): give the --out of a lanro-train run"
            )
        return run

    @property
    def config(self) -> dict:
        """The resolved configuration."""
        return json.loads((self.path / CONFIG_FILE).read_text(encoding="utf-8"))

    def save_config(self, config: dict) -> None:
        """Replace the resolved configuration (``--resume --epochs N`` extends a run)."""
        self._write_json(self.path / CONFIG_FILE, config)

    @property
    def latest(self) -> Path:
        """Directory of the newest checkpoint."""
        return self.path / CHECKPOINTS / "latest"

    @property
    def agent_path(self) -> Path:
        """The policy checkpoint inside the newest checkpoint (what lanro-eval loads)."""
        return self.latest / "agent"

    def has_checkpoint(self) -> bool:
        """Whether a checkpoint was written."""
        return (self.latest / "progress.json").is_file()

    def write_checkpoint(self, write: Callable[[Path], None], progress: dict) -> None:
        """Build a checkpoint with ``write(directory)`` in a temporary directory, add ``progress.json``,
        then swap it in for ``latest``: a crash leaves the previous checkpoint intact."""

        def build(directory: Path) -> None:
            write(directory)
            self._write_json(directory / "progress.json", progress)

        write_directory(self.latest, build)

    def progress(self) -> dict:
        """The counters saved with the newest checkpoint."""
        return json.loads((self.latest / "progress.json").read_text(encoding="utf-8"))

    def log(self, row: dict) -> None:
        """Append one metrics row (flushed to disk), and to TensorBoard when enabled."""
        with open(self.path / METRICS_FILE, "a", encoding="utf-8") as handle:
            handle.write(json.dumps(row) + "\n")
            handle.flush()
            os.fsync(handle.fileno())
        if self._tensorboard is not None:
            step = int(row.get("env_steps") or row.get("updates") or 0)
            for key, value in row.items():
                if isinstance(value, int | float) and not isinstance(value, bool):
                    self._tensorboard.add_scalar(key, value, step)
            self._tensorboard.flush()

    def metrics(self) -> list[dict]:
        """Every metrics row so far."""
        path = self.path / METRICS_FILE
        if not path.is_file():
            return []
        return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines() if line.strip()]

    def truncate_metrics(self, updates: int) -> None:
        """Drop rows logged after the checkpoint being resumed (they will be produced again)."""
        rows = [row for row in self.metrics() if row.get("updates", 0) <= updates]
        tmp = self.path / (METRICS_FILE + ".tmp")
        tmp.write_text("".join(json.dumps(row) + "\n" for row in rows), encoding="utf-8")
        os.replace(tmp, self.path / METRICS_FILE)

    def enable_tensorboard(self) -> None:
        """Also write TensorBoard event files (needs the ``tensorboard`` package)."""
        try:
            from torch.utils.tensorboard import SummaryWriter
        except ImportError:
            raise RunError("--tensorboard needs the tensorboard package: pip install tensorboard") from None
        self._tensorboard = SummaryWriter(str(self.path / "tensorboard"))

    @staticmethod
    def _write_json(path: Path, payload: dict) -> None:
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(payload, indent=2) + "\n", encoding="utf-8")
        os.replace(tmp, path)
