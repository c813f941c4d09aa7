"""Experiments of the paper and reports (L4)."""
