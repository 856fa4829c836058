"""``lanro-train``: the offline and online LCSAC trainers (docs/training.md); the agent itself is
``lanro.agent``."""
