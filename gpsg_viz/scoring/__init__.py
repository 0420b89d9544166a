"""Scores: each method's error against the withheld GPS (or a reference) through its outages."""
