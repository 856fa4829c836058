"""Relabel a dataset into a new one: every original episode, then one episode of relabelled
transitions per source episode that has a hindsight instruction.

Output episode ``i < N`` is input episode ``i`` unchanged, so ``relabel.source_episode`` names an episode
of both the parent and the output. The input is only read.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lanro.datasets import schema as s
from lanro.datasets.provenance import dataset_metadata, parent
from lanro.datasets.reader import LanroDataset
from lanro.datasets.writer import DatasetWriter
from lanro.hindsight.records import Hindsight, relabelled_record
from lanro.hindsight.relabelling import RelabelConfig
from lanro.hipss.checkpoint import HipssCheckpoint
from lanro.hipss.grammar import names_own_goal
from lanro.hipss.metrics import instruction_metrics
from lanro.hipss.sequences import SequenceBatcher, contact_sequences
from lanro.hipss.training import predict
from lanro.relabel.heir import expert_hindsight

HEIR, HIPSS = "heir", "hipss"
METHODS = (HEIR, HIPSS)


@dataclass
class RelabelReport:
    """What a relabelling run did (printed at the end of ``lanro-relabel``)."""

    method: str
    out: Path
    fingerprint: str
    episodes_in: int
    episodes_with_signal: int
    transitions_relabelled: int
    model_accuracy: dict | None = None  # held-out free-running metrics of the HIPSS model
    expert_agreement: dict | None = None  # HIPSS predictions vs the expert's words, where recorded

    def lines(self) -> list[str]:
        """Human-readable summary."""
        signal = "an expert signal" if self.method == HEIR else "a wrong-object contact"
        width = 34
        lines = [
            f"relabelled with {self.method.upper()}: {self.out} [{self.fingerprint}]",
            f"  {'episodes in':<{width}}{self.episodes_in:>7}",
            f"  {'episodes with ' + signal:<{width}}{self.episodes_with_signal:>7}",
            f"  {'transitions relabelled':<{width}}{self.transitions_relabelled:>7}",
        ]
        if self.model_accuracy:
            m = self.model_accuracy
            lines.append(
                f"  model accuracy (held out, free-running): meaning {m['meaning']:.3f}, "
                f"exact {m['exact']:.3f}, colour {m['colour']:.3f}, shape {m['shape']:.3f} (n={m['count']})"
            )
        if self.expert_agreement and self.expert_agreement.get("own_goal"):
            lines.append(
                f"  {'predictions naming the own goal':<{width}}{self.expert_agreement['own_goal']:>7}"
                "  (not relabelled: the episode missed that goal)"
            )
        if self.expert_agreement and self.expert_agreement.get("count"):
            m = self.expert_agreement
            lines.append(
                f"  agreement with the expert: meaning {m['meaning']:.3f} on {m['count']} contacts the "
                "dataset has expert words for (the model never saw them)"
            )
        return lines


def heir_hindsights(source: LanroDataset, hindsight_prob: float, seed: int) -> dict[int, Hindsight]:
    """Episode index -> the expert's hindsight instruction, for original episodes that have one."""
    original = source.episodes["method"] == s.ORIGINAL
    found = {}
    for index in np.flatnonzero((source.episodes["hindsight_step"] >= 0) & original):
        hindsight = expert_hindsight(source.episode(int(index)), int(index), hindsight_prob, seed)
        if hindsight is not None:
            found[int(index)] = hindsight
    return found


def hipss_hindsights(source: LanroDataset, model: HipssCheckpoint) -> tuple[dict[int, Hindsight], dict]:
    """Episode index -> the model's instruction for each wrong-object contact, and the agreement of
    those predictions with the expert's words where the dataset recorded them."""
    model.check_fits(
        source.vocabulary, source.shapes.state, str(source.path), source.environment.observation_version
    )
    language = model.language
    sequences = contact_sequences(source)
    if len(sequences) == 0:
        return {}, {"count": 0}
    tokens = predict(model.model, SequenceBatcher(source), sequences, language)
    goals = source.column(s.INSTRUCTION)[source.episode_bounds[sequences.episodes]]
    own_goal = names_own_goal(language, tokens, goals)
    found = {
        int(episode): Hindsight(step=int(end), instruction=language.decode(words), tokens=words)
        for episode, end, words, own in zip(sequences.episodes, sequences.ends, tokens, own_goal, strict=True)
        if not own
    }
    known = sequences.targets[:, 0] != 0
    agreement = instruction_metrics(tokens[known], sequences.targets[known], language)
    agreement["own_goal"] = int(own_goal.sum())
    return found, agreement


def relabel_dataset(
    source: LanroDataset,
    out: str | Path,
    method: str,
    config: RelabelConfig,
    hindsight_prob: float = 1.0,
    model: HipssCheckpoint | None = None,
    model_accuracy: dict | None = None,
    overwrite: bool = False,
    progress: Callable[[int], None] | None = None,
    command: str = "lanro-relabel",
) -> RelabelReport:
    """Write ``source`` plus its relabelled transitions as a new dataset at ``out``.

    ``method`` is ``"heir"`` (the recorded expert signal, optionally gated by ``hindsight_prob``) or
    ``"hipss"`` (``model`` predicts the instruction at each wrong-object contact).
    """
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}: choose one of {', '.join(METHODS)}")
    agreement = None
    if method == HEIR:
        hindsights = heir_hindsights(source, hindsight_prob, config.seed)
    else:
        if model is None:
            raise ValueError("HIPSS relabelling needs a model")
        hindsights, agreement = hipss_hindsights(source, model)
    params = {**config.as_dict(), **({"hindsight_prob": hindsight_prob} if method == HEIR else {})}
    origin: dict = {"kind": "relabel", "method": method, "params": params}
    if model is not None and method == HIPSS:
        origin["model"] = {"fingerprint": model.fingerprint, "accuracy": model_accuracy}
    metadata = dataset_metadata(
        source.environment,
        origin,
        command,
        [parent(source, f"relabel {method}")],
        **({"model_path": str(model.path)} if model is not None and model.path else {}),
    )
    terminate = bool(source.environment.env_kwargs.get("terminate_on_success", False))
    images = bool(source.shapes.images)
    shapes = dataclasses.replace(source.shapes, relabel=True)
    relabelled = 0
    with DatasetWriter(out, shapes, metadata, overwrite=overwrite) as writer:
        for index in range(source.num_episodes):
            writer.add(source.episode(index, images=images))
            if progress is not None:
                progress(1)
        for index, hindsight in sorted(hindsights.items()):
            record = relabelled_record(
                source.episode(index, images=images), index, hindsight, method, config, terminate
            )
            writer.add(record)
            relabelled += record.length
        path = writer.close()
    written = LanroDataset(path)
    return RelabelReport(
        method=method,
        out=path,
        fingerprint=written.fingerprint,
        episodes_in=source.num_episodes,
        episodes_with_signal=len(hindsights),
        transitions_relabelled=relabelled,
        model_accuracy=model_accuracy,
        expert_agreement=agreement,
    )
