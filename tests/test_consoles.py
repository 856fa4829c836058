"""Everyday consoles: no third-party banner, and ``--help`` shows every default."""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from pathlib import Path

import pytest

from lanro.collect.cli import build_parser as collect_parser
from lanro.datasets.cli import build_parser as data_parser
from lanro.demo import build_parser as demo_parser
from lanro.eval.cli import build_parser as eval_parser
from lanro.relabel.cli import build_parser as relabel_parser
from lanro.train.arguments import build_parser as train_parser

SCRIPTS = ["lanro-collect", "lanro-data", "lanro-relabel", "lanro-train", "lanro-eval", "lanro-demo"]


@pytest.mark.parametrize("script", SCRIPTS)
def test_help_prints_only_the_help(script):
    executable = Path(sys.executable).parent / script
    done = subprocess.run([str(executable), "--help"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and done.stdout.startswith("usage:")
    assert done.stderr == ""  # no "pybullet build time: ..." banner


def test_importing_the_environment_prints_nothing():
    done = subprocess.run(
        [sys.executable, "-c", "import lanro.env"], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0 and done.stdout == "" and done.stderr == ""


def parsers() -> list[argparse.ArgumentParser]:
    found = [collect_parser(), relabel_parser(), train_parser(), eval_parser(), demo_parser()]
    data = data_parser()
    found.append(data)
    for action in data._actions:
        if isinstance(action, argparse._SubParsersAction):
            found.extend(action.choices.values())
    return found


@pytest.mark.parametrize("parser", parsers(), ids=lambda p: p.prog)
def test_help_shows_every_default_and_choice(parser):
    text = parser.format_help()
    for action in parser._actions:
        if not action.option_strings or action.help == argparse.SUPPRESS:
            continue
        option = action.option_strings[0]
        block = re.search(rf"^  (?:-\w, )?{re.escape(option)}\b.*?(?=^  -|\Z)", text, re.S | re.M)
        assert block, f"{parser.prog}: {option} is not in --help"
        unset = action.default is None or action.default is False or action.default in ([], ())
        if not (unset or action.default == argparse.SUPPRESS):
            assert "default" in block.group(0), f"{parser.prog} {option}: its default is not shown"
        if action.choices and not isinstance(action, argparse._SubParsersAction):
            assert all(str(choice) in block.group(0) for choice in action.choices), f"{parser.prog} {option}"
