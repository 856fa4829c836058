"""``lanro-relabel`` and the relabelling core: HEIR (the expert's words) and HIPSS (a learned seq2seq
model) turn a dataset into an augmented one, and the online trainer relabels with the same core
(docs/relabelling.md)."""
