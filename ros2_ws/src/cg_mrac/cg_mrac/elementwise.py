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

"""
The elementwise operations the adaptive laws are written in, for one scenario or for a batch.

Every law (``cg_mrac.laws``), the projection (``cg_mrac.projection``) and the estimator
(``cg_mrac.estimator``) compute with plain ``+ - * /`` on variables that are either Python
floats (one scenario: the MRAC node, ``simulate()``) or numpy arrays with one entry per
scenario (the batched study kernel). What differs between the two is only this table of
functions: ``SCALAR`` (``math``, Python ``if``) and ``ARRAY`` (numpy ufuncs, ``np.where``).
IEEE arithmetic rounds ``+ - * /`` and the square root the same way in both, so a scenario run
alone and the same scenario in a batch give the same bits (``exp``, which libm and numpy may
round differently, is ``math.exp`` entry by entry in both; it only makes constants).
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Callable

import numpy as np

__all__ = ['ARRAY', 'Ops', 'SCALAR']


@dataclass(frozen=True)
class Ops:
    """
    Elementwise functions of one backend.

    where(c, a, b): a where c holds, else b; anywhere(c): whether c holds anywhere; fabs the
    absolute value; the others as in numpy. ``batched`` tells which backend this is.
    """

    batched: bool
    sqrt: Callable[[Any], Any]
    fabs: Callable[[Any], Any]
    maximum: Callable[[Any, Any], Any]
    minimum: Callable[[Any, Any], Any]
    where: Callable[[Any, Any, Any], Any]
    anywhere: Callable[[Any], bool]
    isfinite: Callable[[Any], Any]
    exp: Callable[[Any], Any]


def _exp_each(x: Any) -> np.ndarray:
    # math.exp entry by entry: numpy's vectorised exp may round differently from libm's
    return np.array([math.exp(v) for v in np.ravel(x)]).reshape(np.shape(x))


SCALAR = Ops(batched=False, sqrt=math.sqrt, fabs=abs, maximum=max, minimum=min,
             where=lambda c, a, b: a if c else b, anywhere=bool, isfinite=math.isfinite,
             exp=math.exp)
ARRAY = Ops(batched=True, sqrt=np.sqrt, fabs=np.abs, maximum=np.maximum, minimum=np.minimum,
            where=np.where, anywhere=lambda c: bool(c.any()), isfinite=np.isfinite,
            exp=_exp_each)
