"""Scoring every system against the tracked reference, and the results report."""
