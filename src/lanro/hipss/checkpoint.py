"""Self-contained HIPSS checkpoints: a directory with ``model.safetensors`` (weights and the observation
normaliser) and ``hipss.json`` (architecture, mode, vocabulary, training provenance, held-out metrics).

No pickled Python objects; written to a temporary directory and renamed into place. The weights'
fingerprint and a seal over the whole of ``hipss.json`` bind the recorded metrics (which the relabelling
gate trusts) and vocabulary to the weights: an edited metric, word or weight is refused on loading.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import torch
from safetensors.torch import load_file, save

from lanro.atomic import write_directory, write_file
from lanro.env.language import Language
from lanro.env.layout import OBSERVATION_VERSION
from lanro.env.modes import Mode
from lanro.file_hashes import record_problem, sealed
from lanro.hipss.model import HipssArchitecture, HipssModel
from lanro.ownership import ReplaceRefused, check_replaceable

WEIGHTS_FILE = "model.safetensors"
CONFIG_FILE = "hipss.json"
CHECKPOINT_FORMAT = "lanro-hipss"
CHECKPOINT_VERSION = 2  # 2: hipss.json sealed


class CheckpointError(ValueError):
    """A HIPSS checkpoint is missing, damaged, or does not fit the data it is used on."""


@dataclass
class HipssCheckpoint:
    """A loaded checkpoint: the model (eval mode), its language and its recorded metadata."""

    model: HipssModel
    language: Language
    meta: dict
    path: Path | None = None

    @property
    def fingerprint(self) -> str:
        """Hash of the weights, architecture and vocabulary."""
        return self.meta["fingerprint"]

    def check_fits(
        self, vocabulary: list[str], observation_size: int, where: str, observation_version: int
    ) -> None:
        """Raise CheckpointError unless a dataset's vocabulary, observation size and observation
        version are the model's."""
        self.check_vocabulary(vocabulary, where)
        trained_on = self.meta.get("observation_version", 1)
        if observation_version != trained_on:
            raise CheckpointError(
                f"the HIPSS model {self.path or ''} was trained on observation version {trained_on} but "
                f"{where} has version {observation_version} (docs/environment.md, observation versions): "
                "train a model on this dataset (omit --model)"
            )
        expected = self.model.architecture.observation_size
        if observation_size != expected:
            raise CheckpointError(
                f"the HIPSS model {self.path or ''} reads {expected} observation values but {where} has "
                f"{observation_size} (another number of objects): train a model on a dataset with the "
                "same objects (omit --model)"
            )

    def check_vocabulary(self, vocabulary: list[str], where: str) -> None:
        """Raise CheckpointError unless ``vocabulary`` (of a dataset) is the checkpoint's."""
        if list(vocabulary) != list(self.language.vocabulary):
            extra = sorted(set(vocabulary) - set(self.language.vocabulary))
            raise CheckpointError(
                f"the HIPSS model {self.path or ''} was trained on the {self.language.mode.value} vocabulary "
                f"but {where} uses another ({len(vocabulary)} vs {self.language.size} words"
                f"{', unknown to the model: ' + ', '.join(extra) if extra else ''}): train a model on a "
                "dataset of the same mode (omit --model)"
            )


def weights_fingerprint(state: dict[str, torch.Tensor], architecture: dict, vocabulary: list[str]) -> str:
    """SHA-256 (16 hex characters) of tensor names and bytes, architecture and vocabulary."""
    digest = hashlib.sha256(json.dumps([architecture, vocabulary], sort_keys=True).encode())
    for name in sorted(state):
        digest.update(name.encode())
        digest.update(state[name].detach().contiguous().cpu().numpy().tobytes())
    return digest.hexdigest()[:16]


def save_checkpoint(
    model: HipssModel,
    language: Language,
    path: str | Path,
    extra: dict,
    overwrite: bool = False,
    observation_version: int = OBSERVATION_VERSION,
) -> HipssCheckpoint:
    """Write ``model`` to the directory ``path`` atomically; ``extra`` (training, metrics) goes into the
    JSON; ``observation_version``: that of the episodes it learned from. Refuses to replace an
    existing directory unless ``overwrite``."""
    path = Path(path)
    if path.exists() and not overwrite:
        raise CheckpointError(f"{path} already exists: choose another model directory or pass --overwrite")
    try:
        check_replaceable(path, "HIPSS model")
    except ReplaceRefused as error:
        raise CheckpointError(str(error)) from None
    state = {name: tensor.detach().cpu().contiguous() for name, tensor in model.state_dict().items()}
    architecture = model.architecture.as_dict()
    vocabulary = list(language.vocabulary)
    meta = {
        "format": CHECKPOINT_FORMAT,
        "format_version": CHECKPOINT_VERSION,
        "fingerprint": weights_fingerprint(state, architecture, vocabulary),
        "architecture": architecture,
        "mode": language.mode.value,
        "synonyms": language.synonyms,
        "verbs": list(language.verbs),
        "vocabulary": vocabulary,
        "observation_version": observation_version,
        **extra,
    }

    meta = sealed(meta)

    def write(directory: Path) -> None:
        write_file(directory / WEIGHTS_FILE, save(state))
        (directory / CONFIG_FILE).write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")

    write_directory(path, write)
    return HipssCheckpoint(model=model, language=language, meta=meta, path=path)


def load_checkpoint(path: str | Path) -> HipssCheckpoint:
    """Load a checkpoint directory; CheckpointError names what is missing or wrong."""
    path = Path(path)
    config_path, weights_path = path / CONFIG_FILE, path / WEIGHTS_FILE
    if not config_path.is_file() or not weights_path.is_file():
        raise CheckpointError(
            f"{path} is not a HIPSS model directory (needs {CONFIG_FILE} and {WEIGHTS_FILE}): "
            "pass the directory lanro-relabel --with hipss saved"
        )
    try:
        meta = json.loads(config_path.read_text(encoding="utf-8"))
        problem = record_problem(meta, config_path, CHECKPOINT_FORMAT, CHECKPOINT_VERSION, "HIPSS model")
        if problem:
            raise CheckpointError(problem)
        if not isinstance(meta.get("validation", {}), dict):
            raise CheckpointError(f"{config_path}: validation is not an object: retrain the model")
        architecture = HipssArchitecture(**meta["architecture"])
        language = Language(Mode.parse(meta["mode"]), verbs=tuple(meta["verbs"]), synonyms=meta["synonyms"])
        state = load_file(str(weights_path))
    except CheckpointError:
        raise
    except Exception as error:  # damaged JSON, missing keys, truncated safetensors
        raise CheckpointError(
            f"{path} is damaged ({type(error).__name__}: {error}): retrain the model"
        ) from None
    if list(language.vocabulary) != meta["vocabulary"]:
        raise CheckpointError(f"{config_path}: the stored vocabulary does not match its mode {meta['mode']}")
    model = HipssModel(architecture)
    try:
        model.load_state_dict(state)
    except RuntimeError as error:
        raise CheckpointError(f"{weights_path} does not fit its architecture: {error}") from None
    if (
        weights_fingerprint(model.state_dict(), meta["architecture"], meta["vocabulary"])
        != meta["fingerprint"]
    ):
        raise CheckpointError(f"{weights_path} does not match the fingerprint in {config_path}: retrain")
    model.eval()
    return HipssCheckpoint(model=model, language=language, meta=meta, path=path)
