"""Accuracy of a HIPSS checkpoint on any dataset of its mode.

Two measurements, both free-running and greedy:
- ``successes``: every successful original episode, the target being its instruction (the sequence ends
  at the first success, as in training);
- ``contacts``: every wrong-object contact the dataset recorded expert words for, the target being the
  expert's hindsight instruction (the model sees only the states up to the contact).
"""

from __future__ import annotations

import time

import numpy as np

from lanro.datasets.reader import LanroDataset
from lanro.hipss.checkpoint import HipssCheckpoint
from lanro.hipss.grammar import COLOUR, SHAPE
from lanro.hipss.metrics import confusion, instruction_metrics
from lanro.hipss.sequences import SequenceBatcher, Sequences, contact_sequences, success_sequences
from lanro.hipss.training import predict


def _measure(checkpoint: HipssCheckpoint, dataset: LanroDataset, sequences: Sequences) -> dict:
    sequences = sequences.subset(np.flatnonzero(sequences.targets[:, 0] != 0))
    if len(sequences) == 0:
        return {"metrics": {"count": 0}}
    start = time.perf_counter()
    predicted = predict(checkpoint.model, SequenceBatcher(dataset), sequences, checkpoint.language)
    seconds = time.perf_counter() - start
    language = checkpoint.language
    return {
        "metrics": instruction_metrics(predicted, sequences.targets, language),
        "confusion": {
            "colour": confusion(predicted, sequences.targets, language, COLOUR),
            "shape": confusion(predicted, sequences.targets, language, SHAPE),
        },
        "episodes_per_second": len(sequences) / max(seconds, 1e-9),
    }


def evaluate_hipss(checkpoint: HipssCheckpoint, dataset: LanroDataset) -> dict:
    """The JSON-ready report of ``checkpoint`` on ``dataset`` (vocabularies must match)."""
    checkpoint.check_fits(
        dataset.vocabulary, dataset.shapes.state, str(dataset.path), dataset.environment.observation_version
    )
    trained_on = checkpoint.meta.get("training", {}).get("dataset_fingerprint")
    return {
        "model": str(checkpoint.path),
        "model_fingerprint": checkpoint.fingerprint,
        "dataset": str(dataset.path),
        "dataset_fingerprint": dataset.fingerprint,
        "mode": checkpoint.language.mode.value,
        "trained_on_this_dataset": trained_on == dataset.fingerprint,
        "held_out_at_training": checkpoint.meta.get("validation"),
        "successes": _measure(checkpoint, dataset, success_sequences(dataset)),
        "contacts": _measure(checkpoint, dataset, contact_sequences(dataset)),
    }
