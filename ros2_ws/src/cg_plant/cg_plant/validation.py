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
from typing import Any

from cg_plant.errors import DimensionError, ParameterError
import numpy as np

__all__ = ['as_finite_array', 'check_scalar']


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


def check_scalar(name: str, value: Any, *, lo: float | None = None, hi: float | None = None,
                 lo_open: bool = False, hi_open: bool = False) -> float:
    """Return ``value`` as a finite float inside [lo, hi] (open ends if asked); raise otherwise."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ParameterError(f'{name} must be a real number; found {value!r}')
    v = float(value)
    if not math.isfinite(v):
        raise ParameterError(f'{name} must be finite; found {v}')
    if lo is not None and (v < lo or (lo_open and v == lo)):
        op = '>' if lo_open else '>='
        raise ParameterError(f'{name} must be {op} {lo}; found {v}')
    if hi is not None and (v > hi or (hi_open and v == hi)):
        op = '<' if hi_open else '<='
        raise ParameterError(f'{name} must be {op} {hi}; found {v}')
    return v
