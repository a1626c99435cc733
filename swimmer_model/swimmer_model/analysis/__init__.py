"""Offline and live analysis of runs: cycles, predictions, fits, the report. Pure."""
