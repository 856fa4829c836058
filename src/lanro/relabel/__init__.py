"""Hindsight instruction relabelling: HEIR (the expert's words) and HIPSS (a learned seq2seq model)."""
