"""The issue's HIPSS targets on full-size data (slow: about 5 minutes on 2 cores)."""

import pytest

from lanro.collect.collector import collect
from lanro.collect.config import CollectConfig
from lanro.datasets.reader import LanroDataset
from lanro.hipss.metrics import instruction_metrics
from lanro.hipss.sequences import SequenceBatcher, contact_sequences
from lanro.hipss.training import HipssTrainConfig, predict, train_hipss


@pytest.mark.slow
def test_colorshape_meaning_accuracy_on_2000_noisy_expert_episodes(tmp_path):
    config = CollectConfig(
        mode="colorshape", episodes=2000, policy="noisy-expert", seed=0, hindsight_prob=1.0
    )
    collect(config, tmp_path / "cs", workers=2)
    dataset = LanroDataset(tmp_path / "cs")
    trained = train_hipss(dataset, HipssTrainConfig())
    assert trained.seconds < 600
    assert trained.validation["meaning"] >= 0.85 and trained.validation["valid"] == 1.0
    contacts = contact_sequences(dataset)
    predicted = predict(trained.model, SequenceBatcher(dataset), contacts, trained.language)
    against_expert = instruction_metrics(predicted, contacts.targets, trained.language)
    assert against_expert["meaning"] >= 0.85
