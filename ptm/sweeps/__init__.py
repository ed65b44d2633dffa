"""Optuna sweeps of the map and navigation thresholds, on one machine or many (one storage)."""
