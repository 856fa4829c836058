"""``lanro-demo``: the toolkit's point in a few minutes (collect -> relabel with HEIR and HIPSS -> train
offline on each dataset -> measure on fresh episodes -> a figure and a verdict), through the same
commands users run; ``--quick`` is a smoke run of every stage, online training included; ``--expert``
rolls out the scripted expert in every mode."""

from lanro.demo.cli import build_parser, main

__all__ = ["build_parser", "main"]
