"""Arguments that cannot be right get one line naming the option and its valid range, exit code 2, and
nothing is written: checked at parse time, before any work starts."""

from __future__ import annotations

import pytest

from lanro.collect.cli import main as collect
from lanro.datasets.cli import main as data
from lanro.demo import main as demo
from lanro.eval.cli import main as evaluate
from lanro.relabel.cli import main as relabel
from lanro.train.cli import main as train
from tests.reliability.checks import refused

COMMANDS = {
    "collect": collect,
    "relabel": relabel,
    "train": train,
    "eval": evaluate,
    "data": data,
    "demo": demo,
}

# (id, command, arguments ({w}: the inputs, {o}: a fresh output path), fragment of the message)
CASES = [
    ("collect-episodes-0", "collect", "--episodes 0 --out {o}", "--episodes: 0 is too small"),
    ("collect-seed-negative", "collect", "--seed -1 --out {o}", "--seed: -1 is too small"),
    ("collect-noise-negative", "collect", "--noise -1 --out {o}", "--noise: -1 is out of range"),
    ("collect-epsilon-2", "collect", "--epsilon 2 --out {o}", "--epsilon: 2 is out of range"),
    ("collect-wrong-prob-nan", "collect", "--wrong-object-prob nan --out {o}", "not a finite number"),
    ("collect-num-objects-0", "collect", "--num-objects 0 --out {o}", "--num-objects: 0 is too small"),
    ("collect-num-objects-9", "collect", "--num-objects 9 --out {o}", "--num-objects: 9 is too large"),
    ("collect-workers-0", "collect", "--workers 0 --out {o}", "--workers: 0 is too small"),
    ("collect-hindsight-prob-2", "collect", "--hindsight-prob 2 --out {o}", "--hindsight-prob: 2 is out"),
    ("collect-camera-size", "collect", "--camera --camera-size 3x3 --out {o}", "must lie in 8..1024"),
    ("collect-mode-unknown", "collect", "--mode colour --out {o}", "invalid choice: 'colour'"),
    (
        "collect-noise-for-expert",
        "collect",
        "--policy expert --noise 0.2 --out {o}",
        "--noise does not apply",
    ),
    (
        "collect-checkpoint-scripted",
        "collect",
        "--checkpoint {w}/run --out {o}",
        "--checkpoint does not apply",
    ),
    ("collect-address-local", "collect", "--address auto --out {o}", "--address needs --backend ray"),
    ("collect-camera-size-alone", "collect", "--camera-size 64x64 --out {o}", "--camera-size does not apply"),
    ("collect-resume-overwrite", "collect", "--resume --overwrite --out {o}", "exclude each other"),
    ("collect-policy-no-checkpoint", "collect", "--policy checkpoint --out {o}", "needs --checkpoint"),
    ("relabel-k-0", "relabel", "--with heir --in {w}/def-small --out {o} --k 0", "--k: 0 is too small"),
    (
        "relabel-reward-nan",
        "relabel",
        "--with heir --in {w}/def-small --out {o} --reward-achieved nan",
        "finite",
    ),
    (
        "relabel-reward-inf",
        "relabel",
        "--with heir --in {w}/def-small --out {o} --reward-other inf",
        "finite",
    ),
    (
        "relabel-rule-always",
        "relabel",
        "--with heir --in {w}/def-small --out {o} --relabel-reward always",
        "invalid choice",
    ),
    (
        "relabel-prob-2",
        "relabel",
        "--with heir --in {w}/def-small --out {o} --hindsight-prob 2",
        "out of range",
    ),
    ("relabel-seed-negative", "relabel", "--with heir --in {w}/def-small --out {o} --seed -3", "too small"),
    ("relabel-gate-1.5", "relabel", "--with hipss --in {w}/def-small --out {o} --gate 1.5", "--gate: 1.5"),
    ("relabel-epochs-0", "relabel", "--with hipss --in {w}/def-small --out {o} --epochs 0", "--epochs: 0"),
    (
        "relabel-lr-0",
        "relabel",
        "--with hipss --in {w}/def-small --out {o} --learning-rate 0",
        "out of range",
    ),
    (
        "relabel-model-heir",
        "relabel",
        "--with heir --in {w}/def-small --out {o} --model {w}/hipss",
        "--model does not apply",
    ),
    (
        "relabel-prob-hipss",
        "relabel",
        "--with hipss --in {w}/def-small --out {o} --hindsight-prob 0.5",
        "does not apply",
    ),
    (
        "relabel-epochs-with-model",
        "relabel",
        "--with hipss --model {w}/hipss --in {w}/def-small --out {o} --epochs 3",
        "already trained",
    ),
    (
        "train-steps-0",
        "train",
        "--offline --dataset {w}/def-small --steps 0 --out {o}",
        "--steps: 0 is too small",
    ),
    ("train-steps-negative", "train", "--offline --dataset {w}/def-small --steps -5 --out {o}", "too small"),
    (
        "train-batch-0",
        "train",
        "--offline --dataset {w}/def-small --batch-size 0 --out {o}",
        "--batch-size: 0",
    ),
    (
        "train-eval-episodes-0",
        "train",
        "--offline --dataset {w}/def-small --eval-episodes 0 --out {o}",
        "0 is too small",
    ),
    (
        "train-gamma-2",
        "train",
        "--offline --dataset {w}/def-small --gamma 2 --out {o}",
        "--gamma: 2 is out of range",
    ),
    ("train-gamma-1", "train", "--offline --dataset {w}/def-small --gamma 1 --out {o}", "[0, 1)"),
    ("train-threads-0", "train", "--offline --dataset {w}/def-small --threads 0 --out {o}", "--threads: 0"),
    (
        "train-eval-every-0",
        "train",
        "--offline --dataset {w}/def-small --eval-every 0 --out {o}",
        "--eval-every: 0",
    ),
    ("train-lr-negative", "train", "--offline --dataset {w}/def-small --lr -1 --out {o}", "--lr: -1 is out"),
    ("train-alpha-0", "train", "--offline --dataset {w}/def-small --alpha 0 --out {o}", "--alpha: 0 is out"),
    ("train-bc-nan", "train", "--offline --dataset {w}/def-small --bc-weight nan --out {o}", "finite"),
    (
        "train-relabel-ratio-2",
        "train",
        "--offline --dataset {w}/def-small --relabel-ratio 2 --out {o}",
        "out of range",
    ),
    ("train-seed-negative", "train", "--offline --dataset {w}/def-small --seed -1 --out {o}", "too small"),
    ("train-epochs-0", "train", "--online --epochs 0 --out {o}", "--epochs: 0 is too small"),
    ("train-workers-negative", "train", "--online --workers -1 --out {o}", "--workers: -1 is too small"),
    ("train-mode-unknown", "train", "--online --mode colour --out {o}", "invalid choice: 'colour'"),
    (
        "train-strategy-unknown",
        "train",
        "--online --hindsight heir --strategy later --out {o}",
        "invalid choice",
    ),
    ("train-num-objects-0", "train", "--online --num-objects 0 --out {o}", "--num-objects: 0"),
    ("train-online-steps", "train", "--online --steps 3000 --out {o}", "--steps does not apply to --online"),
    (
        "train-offline-epochs",
        "train",
        "--offline --dataset {w}/def-small --epochs 3 --out {o}",
        "--epochs does not apply",
    ),
    (
        "train-offline-prefill",
        "train",
        "--offline --dataset {w}/def-small --prefill {w}/def-small --out {o}",
        "--prefill does not apply",
    ),
    ("train-none-strategy", "train", "--online --strategy final --out {o}", "--strategy does not apply"),
    (
        "train-none-hipss-gate",
        "train",
        "--online --hindsight heir --hipss-gate 0.5 --out {o}",
        "--hipss-gate does not apply",
    ),
    ("train-address-local", "train", "--online --address auto --out {o}", "--address does not apply"),
    ("train-resume-setting", "train", "--resume {w}/run --lr 0.1", "--lr does not apply with --resume"),
    ("train-resume-offline-epochs", "train", "--resume {w}/run --epochs 5", "this run is offline"),
    ("train-offline-no-dataset", "train", "--offline --out {o}", "needs at least one --dataset"),
    ("eval-episodes-0", "eval", "--policy {w}/run --episodes 0", "--episodes: 0 is too small"),
    ("eval-threads-0", "eval", "--policy {w}/run --threads 0", "--threads: 0 is too small"),
    ("eval-seed-negative", "eval", "--policy {w}/run --seed -1", "--seed: -1 is too small"),
    ("eval-video-negative", "eval", "--policy {w}/run --video -1", "--video: -1 is too small"),
    (
        "eval-dataset-with-policy",
        "eval",
        "--policy {w}/run --dataset {w}/def-small",
        "--dataset does not apply",
    ),
    ("eval-plot-with-policy", "eval", "--policy {w}/run --plot {o}.png", "--plot does not apply"),
    (
        "eval-mode-with-hipss",
        "eval",
        "--hipss {w}/hipss --dataset {w}/def-small --mode color",
        "--mode does not apply",
    ),
    ("eval-hipss-no-dataset", "eval", "--hipss {w}/hipss", "--hipss needs --dataset"),
    ("eval-address-local", "eval", "--policy {w}/run --address auto", "--address does not apply"),
    ("eval-out-with-compare", "eval", "--compare {w}/run --out {o}", "--out does not apply to --compare"),
    ("data-unknown-command", "data", "frobnicate", "invalid choice: 'frobnicate'"),
    ("data-export-format", "data", "export {w}/def-small --format rlds --out {o}", "invalid choice: 'rlds'"),
    # numbers checked against their meaning: seeds every library accepts, critics that exist, finite
    # float32 values, memory the machine has
    (
        "collect-seed-2-64",
        "collect",
        "--seed 18446744073709551616 --out {o}",
        "use an integer in 0..2147483647",
    ),
    (
        "relabel-seed-2-64",
        "relabel",
        "--with heir --in {w}/def-small --out {o} --seed 2147483648",
        "too large",
    ),
    ("train-seed-2-64", "train", "--online --seed 18446744073709551616 --out {o}", "too large"),
    ("eval-seed-2-64", "eval", "--policy {w}/run --seed 18446744073709551616", "too large"),
    (
        "train-target-critics-above",
        "train",
        "--online --critics 2 --target-critics 3 --out {o}",
        "more than the 2",
    ),
    (
        "train-target-critics-single",
        "train",
        "--online --single-critic --target-critics 2 --out {o}",
        "more than the 1",
    ),
    (
        "train-single-critic-critics",
        "train",
        "--online --single-critic --critics 3 --out {o}",
        "with --single-critic",
    ),
    (
        "train-target-entropy-nan",
        "train",
        "--online --target-entropy nan --out {o}",
        "--target-entropy: nan is not",
    ),
    (
        "relabel-reward-float32",
        "relabel",
        "--with heir --in {w}/def-small --out {o} --reward-achieved 1e39",
        "32-bit",
    ),
    (
        "train-batch-beyond-memory",
        "train",
        "--offline --dataset {w}/def-small --batch-size 100000000 --out {o}",
        "GB",
    ),
    ("train-replay-beyond-memory", "train", "--online --replay-size 100000000000 --out {o}", "--replay-size"),
    ("eval-workers-0", "eval", "--policy {w}/run --workers 0", "--workers: 0 is too small"),
    ("demo-workers-0", "demo", "--workers 0", "--workers: 0 is too small"),
]


@pytest.mark.parametrize(("case", "command", "arguments", "fragment"), CASES, ids=[c[0] for c in CASES])
def test_bad_argument_is_one_line_and_writes_nothing(
    inputs, tmp_path, capsys, case, command, arguments, fragment
):
    out = tmp_path / "out"
    argv = arguments.format(w=inputs, o=out).split()
    refused(capsys, COMMANDS[command], argv, 2, fragment)
    assert not out.exists() and list(tmp_path.iterdir()) == []
