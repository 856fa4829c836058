"""A training run's directory: resolved config, metrics as JSON lines, checkpoints.

runs/<name>/config.json            what was asked, fully resolved
runs/<name>/metrics.jsonl          one JSON object per evaluation
runs/<name>/checkpoints/latest/    the newest checkpoint (weights, optimisers, counters)
runs/<name>/checkpoints/best/      the policy of the best evaluation so far (what lanro-eval can load)
runs/<name>/tensorboard/           with --tensorboard

A checkpoint's (and the best policy's) ``progress.json`` records the SHA-256 of every file of the
checkpoint and is sealed, so a damaged or edited checkpoint is refused with a one-line error before it
is resumed or evaluated. The caller holds the run's lock (:mod:`lanro.locking`) while it works on a
run.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from collections.abc import Callable
from pathlib import Path

from lanro.atomic import clean_leftovers, replace_directory, temporary_sibling, write_directory
from lanro.file_hashes import is_sealed, matches, records_of, sealed, tree_files
from lanro.ownership import check_replaceable

CONFIG_FILE, METRICS_FILE, CHECKPOINTS = "config.json", "metrics.jsonl", "checkpoints"
PROGRESS_FILE = "progress.json"
# config.json's record of which data the run learned from: the content fingerprint of each input dataset
# (offline: --dataset, online: --prefill), in their order; provenance, not a setting
INPUT_FINGERPRINTS = "dataset_fingerprints"


# settings a resumed run may change (lanro-train --resume --epochs N, --steps N, --backend): left out
# of the config digest each checkpoint records, so that the digest tells a hand-edited config.json
ADJUSTABLE = ("epochs", "steps", "backend", "address")
CONFIG_DIGEST = "config_sha256"


class RunError(ValueError):
    """A run directory cannot be created or resumed as asked."""


def config_digest(config: dict) -> str:
    """SHA-256 of a run's configuration in canonical JSON, without what ``--resume`` may change."""
    kept = {key: value for key, value in config.items() if key not in ADJUSTABLE}
    return hashlib.sha256(json.dumps(kept, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


class RunDirectory:
    """Create a new run directory or open an existing one to resume."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._tensorboard = None
        self._progress: dict | None = None

    @staticmethod
    def check_new(path: str | Path, overwrite: bool = False) -> None:
        """Raise RunError unless a new run may be created at ``path`` (absent, or a run directory the
        toolkit wrote and ``overwrite``)."""
        path = Path(path)
        if path.exists() or path.is_symlink():
            if not overwrite and (path / CONFIG_FILE).is_file():
                raise RunError(
                    f"{path} already exists: continue it with lanro-train --resume {path}, "
                    "choose another --out, or pass --overwrite"
                )
            if not overwrite and path.is_dir() and not any(path.iterdir()):
                raise RunError(f"{path} already exists (empty): choose another --out or pass --overwrite")
            if not overwrite:
                raise RunError(f"{path} already exists and is not a run: choose another --out")
            check_replaceable(path, "run")

    @classmethod
    def create(
        cls, path: str | Path, config: dict, overwrite: bool = False, inputs: list[str] | None = None
    ) -> RunDirectory:
        """A fresh run; refuses an existing directory unless ``overwrite``, and then replaces only a run
        directory. The new directory is built aside and swapped in whole. ``inputs``: the fingerprints
        of the datasets it learns from, recorded in its config as ``dataset_fingerprints``."""
        if inputs:
            config = {**config, INPUT_FINGERPRINTS: list(inputs)}
        run = cls(path)
        clean_leftovers(run.path)  # first: it may restore a run a killed replacement moved aside
        cls.check_new(run.path, overwrite)
        run.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = temporary_sibling(run.path)
        tmp.mkdir()
        try:
            run._write_json(tmp / CONFIG_FILE, config)
            (tmp / METRICS_FILE).touch()
            replace_directory(tmp, run.path)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        return run

    @classmethod
    def open(cls, path: str | Path) -> RunDirectory:
        """An existing run, read-only (its configuration is checked)."""
        run = cls(path)
        if not (run.path / CONFIG_FILE).is_file():
            raise RunError(
                f"{run.path} is not a run directory (no {CONFIG_FILE}): give the --out of a lanro-train run"
            )
        run.config  # noqa: B018 - readable and an object, or a RunError now
        if not (run.path / METRICS_FILE).is_file():
            raise RunError(
                f"{run.path / METRICS_FILE} is missing: the run is damaged (its curve is lost); start "
                "it over with --overwrite"
            )
        return run

    def prepare_resume(self) -> None:
        """Before continuing the run (its lock held): remove what a killed checkpoint write left, verify
        the newest checkpoint and that the configuration is the one it was trained with, and refuse a
        run whose checkpoint is gone though its evaluations say one was written."""
        clean_leftovers(self.latest)
        clean_leftovers(self.best)
        if self.has_checkpoint():
            recorded = self.progress().get(CONFIG_DIGEST)
            if recorded is not None and recorded != config_digest(self.config):
                raise RunError(
                    f"{self.path / CONFIG_FILE} was edited after the checkpoint was written (it no longer "
                    "matches the configuration the run was trained with): restore it, or start the run "
                    "over with --overwrite"
                )
        elif (logged := len(self.metrics())) > 1:  # the first checkpoint follows the first evaluation
            raise RunError(
                f"{self.latest} is missing though {logged} evaluations of the run were "
                "logged: its checkpoint was deleted or moved; put it back, or start the run over with "
                "--overwrite"
            )
        self.best_record()

    @property
    def config(self) -> dict:
        """The resolved configuration."""
        path = self.path / CONFIG_FILE
        try:
            config = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
            raise RunError(f"{path} is damaged ({error}): the run cannot be resumed") from None
        if not isinstance(config, dict) or config.get("trainer") not in ("offline", "online"):
            raise RunError(f"{path} does not describe a lanro-train run: the run cannot be resumed")
        return config

    def save_config(self, config: dict) -> None:
        """Replace the resolved configuration (``--resume --epochs N`` extends a run), keeping the record
        of its input datasets."""
        inputs = self.config.get(INPUT_FINGERPRINTS)
        self._write_json(
            self.path / CONFIG_FILE, config if inputs is None else {**config, INPUT_FINGERPRINTS: inputs}
        )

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
        return (self.latest / PROGRESS_FILE).is_file()

    def resumable(self) -> bool:
        """Whether a checkpoint exists, or was caught half-way through being replaced (the previous one
        then sits aside, and the next open puts it back)."""
        return self.has_checkpoint() or any(self.latest.parent.glob(f".{self.latest.name}.replaced-*"))

    @property
    def best(self) -> Path:
        """Directory of the policy of the best evaluation so far (``lanro-eval --policy`` loads it)."""
        return self.path / CHECKPOINTS / "best"

    def write_checkpoint(self, write: Callable[[Path], None], progress: dict) -> None:
        """Build a checkpoint with ``write(directory)`` in a temporary directory, add ``progress.json``,
        then swap it in for ``latest``: a crash leaves the previous checkpoint intact."""
        self._write_sealed(self.latest, write, {**progress, CONFIG_DIGEST: config_digest(self.config)})
        self._progress = None

    def keep_if_best(self, success: float, write: Callable[[Path], None], record: dict) -> bool:
        """Keep the policy ``write(directory)`` writes as ``best`` when its evaluation ``success`` is
        above the best kept so far (ties keep the earlier one), with ``record`` (when it was evaluated)
        in its ``progress.json``. Call it before :meth:`write_checkpoint`: a run resumed from the
        previous checkpoint then meets this evaluation again and finds it kept. Returns whether kept."""
        kept = self.best_record()
        if kept is not None and success <= kept["eval_success"]:
            return False
        self._write_sealed(self.best, write, {**record, "eval_success": success})
        return True

    def save_evaluated(
        self,
        success: float,
        write_policy: Callable[[Path], None],
        when: dict,
        progress: dict,
        write_state: Callable[[Path], None] | None = None,
    ) -> None:
        """What both trainers do after an evaluation: keep the policy as ``best`` when ``success`` is the
        run's best so far (``when`` recording the point of training), then write the checkpoint
        (``write_state``, by default the policy alone, with ``progress``), in that order: a run
        resumed from the previous checkpoint meets this evaluation again and finds it kept."""
        self.keep_if_best(success, write_policy, when)
        self.write_checkpoint(write_state or write_policy, progress)

    def best_record(self, fix: str | None = None) -> dict | None:
        """The kept best policy's record (``eval_success`` and when), once its files are verified;
        ``None`` before the first evaluation (a RunError ending with ``fix`` when it is damaged; by
        default the fix of a run to resume)."""
        if not (self.best / PROGRESS_FILE).is_file():
            return None
        fix = fix or f"remove {self.best} and resume"
        record = self._verified(self.best, "the kept best policy", fix)
        if not isinstance(record.get("eval_success"), int | float):
            raise RunError(f"{self.best / PROGRESS_FILE} has no eval_success: {fix}")
        return record

    def _write_sealed(self, target: Path, write: Callable[[Path], None], progress: dict) -> None:
        def build(directory: Path) -> None:
            write(directory)
            files = records_of(directory, tree_files(directory))
            self._write_json(directory / PROGRESS_FILE, sealed({**progress, "files": files}))

        write_directory(target, build)

    def progress(self, fix: str | None = None) -> dict:
        """The counters saved with the newest checkpoint, once the checkpoint is verified: every file
        as it was written, the record sealed (else a RunError saying so, ending with ``fix``; by
        default the fix of a run to resume)."""
        if self._progress is None:
            fix = fix or "start the run over with --overwrite"
            self._progress = self._verified(self.latest, "the checkpoint", fix)
        return self._progress

    @staticmethod
    def _verified(directory: Path, what: str, fix: str) -> dict:
        """The sealed ``progress.json`` of ``directory`` (``what``, for the error) once every file it lists
        is as written; else a RunError ending with ``fix``."""
        path = directory / PROGRESS_FILE
        damaged = f"{what} {directory} is damaged or was modified"
        try:
            progress = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
            raise RunError(f"{damaged} ({path}: {error}): {fix}") from None
        if not is_sealed(progress) or not isinstance(progress.get("files"), dict):
            raise RunError(f"{damaged} ({path} was edited): {fix}")
        for name, record in progress["files"].items():
            if not matches(directory, name, record):
                raise RunError(f"{damaged} ({name} differs): {fix}")
        extra = set(tree_files(directory, (PROGRESS_FILE,))) - set(progress["files"])
        if extra:
            raise RunError(f"{damaged} ({sorted(extra)[0]} was added): {fix}")
        return progress

    def log(self, row: dict) -> None:
        """Append one metrics row (flushed to disk), and to TensorBoard when enabled; a failed write
        (full disk) leaves the file as it was."""
        path = self.path / METRICS_FILE
        size = path.stat().st_size if path.exists() else 0
        try:
            with open(path, "a", encoding="utf-8") as handle:
                handle.write(json.dumps(row) + "\n")
                handle.flush()
                os.fsync(handle.fileno())
        except OSError:
            with open(path, "r+b") as handle:
                handle.truncate(size)
            raise
        if self._tensorboard is not None:
            step = int(row.get("env_steps") or row.get("updates") or 0)
            for key, value in row.items():
                if isinstance(value, int | float) and not isinstance(value, bool):
                    self._tensorboard.add_scalar(key, value, step)
            self._tensorboard.flush()

    def metrics(self) -> list[dict]:
        """Every metrics row so far (a RunError names a damaged line)."""
        path = self.path / METRICS_FILE
        if not path.is_file():
            return []
        rows = []
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if not line.strip():
                continue
            try:
                row = json.loads(line)
            except json.JSONDecodeError:
                row = None
            if not isinstance(row, dict):
                raise RunError(f"{path}, line {number}, is not a metrics row: the file is damaged")
            rows.append(row)
        return rows

    def truncate_metrics(self, updates: int) -> None:
        """Drop rows logged after the checkpoint being resumed (they will be produced again)."""
        rows = [row for row in self.metrics() if row.get("updates", 0) <= updates]
        tmp = self.path / (METRICS_FILE + ".tmp")
        try:
            tmp.write_text("".join(json.dumps(row) + "\n" for row in rows), encoding="utf-8")
            os.replace(tmp, self.path / METRICS_FILE)
        finally:
            tmp.unlink(missing_ok=True)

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
        try:
            tmp.write_text(json.dumps(payload, indent=2) + "\n", encoding="utf-8")
            os.replace(tmp, path)
        finally:
            tmp.unlink(missing_ok=True)


# what to do about a damaged checkpoint that is only read (evaluated, collected with), not resumed
READ_FIX = "restore the run from a copy, or give another checkpoint (RUN/checkpoints/best or latest)"


def verify_checkpoint(directory: Path, fix: str = READ_FIX) -> None:
    """Check a run checkpoint directory (``checkpoints/latest`` or ``best``) against its sealed
    manifest; a RunError ends with ``fix``."""
    run = RunDirectory(directory.parent.parent)
    if run.best.resolve() == directory.resolve():
        run.best_record(fix)
        return
    if run.latest.resolve() != directory.resolve():
        run = _Detached(directory)
    run.progress(fix)


class _Detached(RunDirectory):
    """A checkpoint directory outside its run (copied elsewhere): checked the same way."""

    def __init__(self, checkpoint: Path) -> None:
        super().__init__(checkpoint.parent)
        self._checkpoint = checkpoint

    @property
    def latest(self) -> Path:
        """The checkpoint itself."""
        return self._checkpoint


def resolve_checkpoint(path: str | Path) -> Path:
    """A run directory (its latest checkpoint, verified against its manifest) or a checkpoint
    directory."""
    path = Path(path)
    if (path / "config.json").is_file() and RunDirectory(path).has_checkpoint():
        run = RunDirectory(path)
        run.progress(READ_FIX)  # every file of the checkpoint as it was written, or a RunError
        return run.agent_path
    for checkpoint, agent in ((path, path / "agent"), (path.parent, path)):
        if (checkpoint / "progress.json").is_file() and (agent / "agent.json").is_file():
            verify_checkpoint(checkpoint)  # a run's checkpoint (or its agent/): its manifest, checked
            return agent
    return path
