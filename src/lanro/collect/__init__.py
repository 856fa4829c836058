"""Data collection: rollouts of scripted (and later learned) policies into datasets."""
