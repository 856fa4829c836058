"""``lanro-eval``: trained policies and HIPSS models measured, runs compared and plotted
(docs/evaluation.md)."""
