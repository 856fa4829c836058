"""Language-conditioned SAC (LCSAC): one agent, an offline and an online trainer (SPEC §4)."""
