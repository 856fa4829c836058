"""Datasets named without a path go to, and are found in, the shared data root ($LANRO_DATA_ROOT)."""

from __future__ import annotations

from lanro.collect.cli import main as collect
from lanro.datasets.cli import main as data
from lanro.datasets.reader import LanroDataset
from lanro.relabel.cli import main as relabel


def test_names_go_to_the_data_root_and_are_found_there(tmp_path, monkeypatch, capsys):
    root, elsewhere = tmp_path / "root", tmp_path / "elsewhere"
    root.mkdir()
    elsewhere.mkdir()
    monkeypatch.setenv("LANRO_DATA_ROOT", str(root))
    monkeypatch.setenv("LANRO_NO_PROGRESS", "1")
    monkeypatch.chdir(elsewhere)
    assert collect(["--episodes", "2", "--policy", "mixed", "--hindsight", "--out", "def-a"]) == 0
    assert (root / "def-a" / "meta" / "lanro.json").is_file()
    assert collect(["--episodes", "3", "--policy", "expert", "--seed", "4"]) == 0  # the card's command
    named = root / "default-expert-3ep-seed4"
    assert LanroDataset(named).num_episodes == 3
    assert str(named) in capsys.readouterr().out  # it says where the dataset went
    assert relabel(["--with", "heir", "--in", "def-a", "--out", "def-a-heir"]) == 0
    assert data(["merge", "def-a", "default-expert-3ep-seed4", "--out", "def-all"]) == 0
    assert list(elsewhere.iterdir()) == []  # nothing landed in the working directory
    capsys.readouterr()
    assert data(["list"]) == 0
    listing = capsys.readouterr().out
    for name in ("def-a", "def-a-heir", "def-all", "default-expert-3ep-seed4"):
        assert f"\n{name} " in listing
    explicit = tmp_path / "here" / "def-b"  # a path stays a path
    assert collect(["--episodes", "2", "--out", str(explicit)]) == 0 and explicit.is_dir()
