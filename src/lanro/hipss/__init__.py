"""HIPSS as a library: a seq2seq model that predicts the instruction an episode fulfilled from its state
sequence, with its training, metrics and checkpoints (docs/relabelling.md)."""
