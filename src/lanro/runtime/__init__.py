"""What every stage shares: rolling out an episode, seeds, shards, worker pools (local and Ray),
evaluation results, run directories (docs/architecture.md)."""
