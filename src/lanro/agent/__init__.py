"""The LCSAC agent as a library: networks, the fused update, checkpoints and the trained policy
(docs/training.md). Collection and evaluation use it without importing a trainer."""
