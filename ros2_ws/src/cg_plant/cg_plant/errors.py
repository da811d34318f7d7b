"""Error types shared by the cg-mrac packages (subclass built-ins, as numpy/scipy do)."""

__all__ = ['DimensionError', 'ParameterError']


class DimensionError(ValueError):
    """An array argument has the wrong shape."""


class ParameterError(ValueError):
    """A scalar argument is non-finite, of the wrong type or outside its range."""
