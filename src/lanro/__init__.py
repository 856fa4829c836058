"""LANRO toolkit: language-conditioned Panda environment, datasets and hindsight-instruction relabelling."""

__version__ = "0.1.0"
