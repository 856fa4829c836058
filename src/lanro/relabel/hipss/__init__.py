"""HIPSS: predict the instruction an episode fulfilled from its state sequence (SPEC §3)."""
