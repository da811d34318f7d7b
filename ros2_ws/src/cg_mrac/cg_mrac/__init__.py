"""Robust MRAC augmentation of the baseline pitch controller (pure numpy/scipy)."""
