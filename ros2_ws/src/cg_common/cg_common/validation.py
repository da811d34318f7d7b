# Copyright 2026 cg-mrac developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""Input checks with messages that name the argument and say expected vs found."""
from __future__ import annotations

import math
import re
import sys
from typing import Any

from cg_common.errors import DimensionError, ParameterError
import numpy as np

__all__ = ['as_finite_array', 'check_scalar', 'float_from_text', 'range_text']

#: Spellings of NaN and infinity in C (strtod, what rcl's parameter parser uses), Python and
#: YAML 1.1 (``.nan``, ``.inf``); YAML's own loader reads ``nan`` and ``inf`` as strings.
_NONFINITE = {'nan': math.nan, 'inf': math.inf, 'infinity': math.inf}
_DECIMAL = re.compile(r'[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?')


def as_finite_array(name: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
    """
    Return ``value`` as a float array of ``shape``; raise if the shape or any entry is bad.

    A 1-D input of the right size is accepted for an (n, 1) or (1, n) shape.
    """
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as err:
        raise ParameterError(f'{name} must be numeric; found {value!r}') from err
    if arr.shape != shape and arr.size == math.prod(shape) and (arr.ndim <= 1 or 1 in shape):
        arr = arr.reshape(shape)
    if arr.shape != shape:
        raise DimensionError(
            f'Incompatible dimensions of {name}; expected {shape} but found {arr.shape}')
    if not np.isfinite(arr).all():
        raise ParameterError(f'{name} must be finite; found {arr.tolist()}')
    return arr


def float_from_text(text: Any) -> float | None:
    """
    Return the float that the text ``text`` spells as C's ``strtod`` reads it, else None.

    ``1e3``, ``-2.5E-4``, ``nan``, ``-inf``, ``.inf`` (YAML 1.1): command lines and parameter
    files spell numbers as text that YAML's loader keeps as a string (it wants ``1.0e+3``), while
    rcl's parameter parser reads them as doubles. Read as numbers, NaN and inf are then refused
    by the range checks as not finite, rather than as not numbers. Non-strings give None.
    """
    if not isinstance(text, str):
        return None
    word = text.strip()
    if _DECIMAL.fullmatch(word):
        return float(word)
    word = word.lower()
    sign = -1.0 if word.startswith('-') else 1.0
    word = word[1:] if word[:1] in '+-' and word else word
    word = word[1:] if word.startswith('.') else word
    value = _NONFINITE.get(word)
    return None if value is None else sign * value


def range_text(lo: float | None = None, hi: float | None = None, *, lo_open: bool = False,
               hi_open: bool = False) -> str:
    """Return the allowed range as text: ``'>= 0'``, ``'<= 1'``, ``'(0, 1]'``, or ``''``."""
    if lo is not None and hi is not None:
        return f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
    if lo is not None:
        return f"{'>' if lo_open else '>='} {lo:g}"
    if hi is not None:
        return f"{'<' if hi_open else '<='} {hi:g}"
    return ''


def check_scalar(name: str, value: Any, *, lo: float | None = None, hi: float | None = None,
                 lo_open: bool = False, hi_open: bool = False) -> float:
    """
    Return ``value`` as a finite float inside [lo, hi] (open ends if asked); raise otherwise.

    A subnormal number (0 < |v| < 2.2e-308, ``sys.float_info.min``) is refused whatever the
    range: it has lost precision, its reciprocal overflows to inf (a law dividing by it turns
    NaN), and rcl's parameter parser reads it as a string (strtod reports ERANGE), so a node
    could never be given it through a parameter file.
    """
    where = _allowed(lo, hi, lo_open, hi_open)
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ParameterError(f'{name} must be a real number; found {value!r}{where}')
    v = float(value)
    if not math.isfinite(v):
        raise ParameterError(f'{name} must be finite; found {v}{where}')
    if v != 0.0 and abs(v) < sys.float_info.min:
        raise ParameterError(f'{name} must be 0 or at least {sys.float_info.min!r} in magnitude '
                             f'(a normal number); found the subnormal {v!r}{where}')
    if lo is not None and (v < lo or (lo_open and v == lo)):
        op = '>' if lo_open else '>='
        raise ParameterError(f'{name} must be {op} {lo}; found {v}'
                             f'{_allowed(lo, hi, lo_open, hi_open, both=True)}')
    if hi is not None and (v > hi or (hi_open and v == hi)):
        op = '<' if hi_open else '<='
        raise ParameterError(f'{name} must be {op} {hi}; found {v}'
                             f'{_allowed(lo, hi, lo_open, hi_open, both=True)}')
    return v


def _allowed(lo, hi, lo_open: bool, hi_open: bool, both: bool = False) -> str:
    """`` (allowed: <range>)`` for an error message (only with both ends when ``both``)."""
    if both and (lo is None or hi is None):
        return ''
    span = range_text(lo, hi, lo_open=lo_open, hi_open=hi_open)
    return f' (allowed: {span})' if span else ''
