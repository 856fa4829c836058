"""HIPSS on real collected data: the network's fixes, training that learns, checkpoints, the CLI."""

import re

import numpy as np
import pytest
import torch

from lanro.datasets import schema as s
from lanro.datasets.reader import LanroDataset
from lanro.env.language import Language
from lanro.env.modes import Mode
from lanro.hindsight.relabelling import RelabelConfig
from lanro.hipss.augment import SymmetryAugmenter
from lanro.hipss.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from lanro.hipss.grammar import COLOUR, names_own_goal, slot_mask
from lanro.hipss.metrics import instruction_metrics
from lanro.hipss.model import HipssArchitecture, HipssModel
from lanro.hipss.sequences import SequenceBatcher, contact_sequences, success_sequences
from lanro.hipss.training import HipssTrainConfig, predict, train_hipss
from lanro.relabel.cli import main
from lanro.relabel.pipeline import relabel_dataset
from tests.cli import exit_code

QUICK = HipssTrainConfig(epochs=100, patience=100, learning_rate=1e-3, seed=0)


@pytest.fixture(scope="module")
def trained(noisy_default):
    return train_hipss(LanroDataset(noisy_default), QUICK)


def test_sequences_end_at_the_first_success_and_the_first_wrong_contact(noisy_default):
    dataset = LanroDataset(noisy_default)
    successes = success_sequences(dataset)
    for episode, end in zip(successes.episodes[:20], successes.ends[:20], strict=True):
        record = dataset.episode(int(episode))
        assert record.success[end] and not record.success[:end].any()
    contacts = contact_sequences(dataset)
    assert len(contacts) == (dataset.episodes["wrong_contact_step"] >= 0).sum()
    for episode, end, target in zip(contacts.episodes, contacts.ends, contacts.targets, strict=True):
        record = dataset.episode(int(episode))
        assert record.wrong_contact[end] and not record.wrong_contact[:end].any()
        np.testing.assert_array_equal(target, record.hindsight_tokens[end])  # signals recorded for all
    states, lengths = SequenceBatcher(dataset).batch(successes, np.array([0, 1]))
    first = dataset.episode(int(successes.episodes[0]))
    end = successes.ends[0]
    assert lengths[0] == end + 2
    np.testing.assert_array_equal(states[0, : end + 1].numpy(), first.states[: end + 1])
    np.testing.assert_array_equal(states[0, end + 1].numpy(), first.next_states[end])


def test_padding_is_masked_out_of_the_encoding():
    torch.manual_seed(0)
    model = HipssModel(HipssArchitecture(observation_size=6, vocabulary_size=9))
    states = torch.randn(2, 7, 6)
    lengths = torch.tensor([4, 7])
    garbage = states.clone()
    garbage[0, 4:] = 1e3
    torch.testing.assert_close(model.encode(states, lengths), model.encode(garbage, lengths))
    alone = model.encode(states[:1, :4], torch.tensor([4]))
    torch.testing.assert_close(model.encode(states, lengths)[:, :1], alone)


def test_greedy_decoding_starts_from_the_start_token_like_training():
    torch.manual_seed(1)
    model = HipssModel(HipssArchitecture(observation_size=6, vocabulary_size=9)).eval()
    states, lengths = torch.randn(5, 3, 6), torch.tensor([3, 2, 3, 1, 2])
    tokens = model.greedy(states, lengths)
    # Feeding the greedy words back with teacher forcing reproduces them: same start token, same inputs.
    logits = model(states, lengths, tokens)
    torch.testing.assert_close(logits.argmax(-1), tokens)


def test_constrained_decoding_only_emits_instructions_of_the_mode():
    language = Language(Mode.COLORSHAPE)
    mask = torch.from_numpy(slot_mask(language))
    torch.manual_seed(2)
    model = HipssModel(HipssArchitecture(observation_size=6, vocabulary_size=language.size)).eval()
    tokens = model.greedy(torch.randn(64, 4, 6), torch.full((64,), 4), mask).numpy()
    sentences = set(language.all_sentences())
    assert all(language.decode(t) in sentences for t in tokens)


def test_symmetry_augmentation_keeps_observation_and_label_consistent(noisy_default):
    dataset = LanroDataset(noisy_default)
    layout, language = dataset.layout(), dataset.language()
    sequences = success_sequences(dataset)
    indices = np.arange(16)
    states, _ = SequenceBatcher(dataset).batch(sequences, indices)
    augmented, targets = SymmetryAugmenter(layout, language)(
        states.numpy(), sequences.targets[indices], np.random.default_rng(0)
    )
    changed = 0
    for row, index in enumerate(indices):
        last = int(sequences.ends[index]) + 1
        before = language.vocabulary[sequences.targets[index, COLOUR]]
        after = language.vocabulary[targets[row, COLOUR]]
        changed += before != after
        # The goal object is the one whose (renamed) colour the new label names.
        colours = {layout.object_properties(augmented[row, last], i)[0] for i in range(layout.num_objects)}
        assert after in colours
        positions = {tuple(np.round(layout.object_position(augmented[row, last], i), 6)) for i in range(2)}
        original = {
            tuple(np.round(layout.object_position(states[row, last].numpy(), i), 6)) for i in range(2)
        }
        assert positions == original
    assert changed > 0


def test_training_learns_on_real_data(trained):
    losses = [row["loss"] for row in trained.history]
    assert losses[-1] < 0.5 * losses[0]
    chance = 1 / 3  # three colours in Default; the shape is always "square"
    assert trained.validation["meaning"] > chance + 0.2
    assert trained.validation["valid"] == 1.0
    assert trained.validation["count"] == trained.validation_episodes
    assert trained.validation_episodes == round(0.2 * (trained.train_episodes + trained.validation_episodes))


def test_the_model_finds_the_touched_object_without_the_experts_words(noisy_default, trained):
    dataset = LanroDataset(noisy_default)
    contacts = contact_sequences(dataset)
    predicted = predict(trained.model, SequenceBatcher(dataset), contacts, trained.language)
    metrics = instruction_metrics(predicted, contacts.targets, trained.language)
    assert metrics["count"] >= 40 and metrics["meaning"] > 0.6


def test_training_is_deterministic(noisy_default):
    dataset = LanroDataset(noisy_default)
    config = HipssTrainConfig(epochs=3, patience=3, seed=4)
    a, b = train_hipss(dataset, config), train_hipss(dataset, config)
    for (name, x), y in zip(a.model.state_dict().items(), b.model.state_dict().values(), strict=True):
        torch.testing.assert_close(x, y, rtol=0, atol=0, msg=name)
    assert [r["loss"] for r in a.history] == [r["loss"] for r in b.history]


def test_checkpoint_round_trip(noisy_default, trained, tmp_path):
    dataset = LanroDataset(noisy_default)
    saved = save_checkpoint(
        trained.model, trained.language, tmp_path / "m", {"validation": trained.validation}
    )
    loaded = load_checkpoint(tmp_path / "m")
    assert loaded.fingerprint == saved.fingerprint and loaded.meta["validation"] == trained.validation
    sequences = success_sequences(dataset)
    batcher = SequenceBatcher(dataset)
    np.testing.assert_array_equal(
        predict(loaded.model, batcher, sequences, loaded.language),
        predict(trained.model, batcher, sequences, trained.language),
    )
    assert sorted(p.name for p in (tmp_path / "m").iterdir()) == ["hipss.json", "model.safetensors"]
    with pytest.raises(CheckpointError, match="already exists"):
        save_checkpoint(trained.model, trained.language, tmp_path / "m", {})


def test_checkpoint_errors(trained, tmp_path, mixed_colorshape):
    with pytest.raises(CheckpointError, match="not a HIPSS model directory"):
        load_checkpoint(tmp_path)
    saved = save_checkpoint(trained.model, trained.language, tmp_path / "m", {})
    with pytest.raises(CheckpointError, match="vocabulary"):
        saved.check_vocabulary(LanroDataset(mixed_colorshape).vocabulary, "cs-mixed")
    weights = tmp_path / "m" / "model.safetensors"
    weights.write_bytes(weights.read_bytes()[:100])
    with pytest.raises(CheckpointError, match="damaged"):
        load_checkpoint(tmp_path / "m")


def hipss(*args):
    return exit_code(main, ["--with", "hipss", *args])


def test_cli_trains_relabels_and_reuses_the_model(noisy_default, tmp_path, capsys):
    model_dir = tmp_path / "runs" / "hipss-def"
    out = tmp_path / "def-hipss"
    code = hipss(
        "--in",
        noisy_default,
        "--out",
        out,
        "--save-model",
        model_dir,
        "--epochs",
        100,
        "--patience",
        100,
        "--learning-rate",
        "1e-3",
        "--gate",
        0.5,
    )
    report = capsys.readouterr().out
    assert code == 0, report
    assert "transitions relabelled" in report and "model accuracy" in report
    source, relabelled = LanroDataset(noisy_default), LanroDataset(out)
    model = load_checkpoint(model_dir)
    assert relabelled.content["source"]["model"]["fingerprint"] == model.fingerprint
    assert model.meta["training"]["dataset_fingerprint"] == source.fingerprint
    contacts = (source.episodes["wrong_contact_step"] >= 0).sum()
    own_goal = re.search(r"predictions naming the own goal\s+(\d+)", report)
    dropped = int(own_goal.group(1)) if own_goal else 0  # they are not hindsight instructions
    assert relabelled.num_episodes == source.num_episodes + contacts - dropped
    sentences = set(source.language().all_sentences())
    for index in range(source.num_episodes, relabelled.num_episodes):
        record = relabelled.episode(index)
        assert record.method == "hipss" and record.instruction in sentences
        contact = source.episode(record.source_episode).wrong_contact_step
        assert record.source_steps.tolist() == list(range(contact + 1))  # the default: the approach
    assert (relabelled.column(s.RELABEL_METHOD)[relabelled.episode_bounds[source.num_episodes] :] == 2).all()
    # Reuse on another dataset of the same mode: the gate is measured on that dataset's successes.
    again = tmp_path / "again"
    assert hipss("--in", noisy_default, "--out", again, "--model", model_dir, "--gate", 0.5) == 0
    assert LanroDataset(again).fingerprint == relabelled.fingerprint


def test_cli_gate_and_force(noisy_default, tmp_path, capsys):
    model_dir = tmp_path / "m"
    args = ["--in", noisy_default, "--epochs", 2, "--save-model", model_dir]
    assert hipss(*args, "--out", tmp_path / "gated", "--gate", 1.0) == 3
    error = capsys.readouterr().err
    assert "below the gate 1.0" in error and "--force" in error
    assert not (tmp_path / "gated").exists() and model_dir.is_dir()
    assert (
        hipss(
            "--in",
            noisy_default,
            "--model",
            model_dir,
            "--out",
            tmp_path / "forced",
            "--gate",
            1.0,
            "--force",
        )
        == 0
    )
    assert LanroDataset(tmp_path / "forced").num_episodes > LanroDataset(noisy_default).num_episodes


def test_cli_refuses_a_model_of_another_vocabulary(
    noisy_default, mixed_colorshape, trained, tmp_path, capsys
):
    save_checkpoint(trained.model, trained.language, tmp_path / "m", {"validation": trained.validation})
    assert hipss("--in", mixed_colorshape, "--model", tmp_path / "m", "--out", tmp_path / "x") == 1
    assert "vocabulary" in capsys.readouterr().err and not (tmp_path / "x").exists()


def test_cli_refuses_to_replace_a_saved_model(noisy_default, tmp_path, capsys):
    (tmp_path / "m").mkdir()
    assert hipss("--in", noisy_default, "--save-model", tmp_path / "m", "--out", tmp_path / "x") == 1
    assert "reuse it with --model" in capsys.readouterr().err


def test_a_prediction_naming_the_own_goal_is_recognised_across_verbs_and_synonyms():
    language = Language(Mode.SHAPE, synonyms=True)
    same = [language.encode("touch the red square")], [language.encode("reach the red block")]
    other_colour = [language.encode("touch the red square")], [language.encode("touch the green square")]
    other_shape = [language.encode("touch the red square")], [language.encode("touch the red cylinder")]
    assert names_own_goal(language, *same).tolist() == [True]
    assert names_own_goal(language, *other_colour).tolist() == [False]
    assert names_own_goal(language, *other_shape).tolist() == [False]


def test_hipss_relabels_no_episode_with_its_own_goal(noisy_default, trained, tmp_path):
    source = LanroDataset(noisy_default)
    model = save_checkpoint(
        trained.model, trained.language, tmp_path / "m", {"validation": trained.validation}
    )
    report = relabel_dataset(source, tmp_path / "out", "hipss", RelabelConfig(), model=model)
    out = LanroDataset(report.out)
    instructions = out.episode_instructions()
    source_instructions = source.episode_instructions()
    language = source.language()
    relabelled = np.flatnonzero(out.episodes["method"] != s.ORIGINAL)
    assert len(relabelled) == report.episodes_with_signal > 0
    for index in relabelled:
        parent = int(out.episodes["source_episode"][index])
        assert language.parse_object(instructions[index]) != language.parse_object(
            source_instructions[parent]
        )
    contacts = len(contact_sequences(source))
    assert report.episodes_with_signal + report.expert_agreement["own_goal"] == contacts
