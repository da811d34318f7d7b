"""Linearised ADMIRE pitch-axis plant with a moving centre of gravity (pure numpy/scipy)."""
