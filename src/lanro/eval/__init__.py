"""Evaluation of trained models: HIPSS instruction predictors (policies follow with the trainer)."""
