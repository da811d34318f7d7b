"""Baseline LQ pitch controller with unit-gain feedforward and integral action (pure numpy/scipy)."""
