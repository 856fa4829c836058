"""``lanro-collect``: rollouts of scripted or trained policies into datasets (docs/datasets.md)."""
