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


"""Settings records: one declaration gives validation, errors and defaults."""
from dataclasses import dataclass
import re

from cg_common.errors import ParameterError
from cg_common.settings import (coerce_value, setting, setting_specs, validate_settings,
                                with_changes)
from cg_common.validation import check_scalar, range_text
import pytest


@dataclass(frozen=True)
class Example:
    """A settings record with one field of every kind."""

    gain: float = setting(1.0, 'a gain', unit='1/s', lo=0.0, lo_open=True, hi=10.0)
    count: int = setting(3, 'a count', lo=1, hi=5)
    mode: str = setting('a', 'a mode', choices=('a', 'b'), read_only=True)
    on: bool = setting(True, 'a switch')
    weights: tuple = setting((1.0, 2.0), 'two weights', lo=0.0)

    def __post_init__(self) -> None:
        validate_settings(self)


@pytest.mark.parametrize('changes, message', [
    ({'gain': 0.0}, 'gain must be > 0.0; found 0.0 (allowed: (0, 10])'),
    ({'gain': 11}, 'gain must be <= 10.0; found 11.0 (allowed: (0, 10])'),
    ({'gain': float('nan')}, 'gain must be finite; found nan (allowed: (0, 10])'),
    ({'gain': True}, 'gain must be a real number; found True'),
    ({'count': 2.0}, 'count must be an integer; found 2.0'),
    ({'count': 6}, 'count must be <= 5; found 6.0 (allowed: [1, 5])'),
    ({'mode': 'c'}, "mode must be one of ['a', 'b']; found 'c'"),
    ({'on': 1}, 'on must be a bool; found 1'),
    ({'weights': (1.0,)}, 'weights must be a list of 2 numbers; found (1.0,)'),
    ({'weights': (1.0, -1.0)}, 'weights[1] must be >= 0.0; found -1.0'),
    ({'nope': 1}, "unknown setting(s) ['nope'] for Example"),
])
def test_a_bad_value_names_the_setting_the_value_and_the_range(changes, message):
    with pytest.raises(ParameterError, match=re.escape(message)):
        with_changes(Example(), **changes)


def test_values_are_normalised_and_specs_describe_every_field():
    assert with_changes(Example(), gain=2, weights=[0, 1]) == Example(gain=2.0, weights=(0.0, 1.0))
    specs = setting_specs(Example)
    assert list(specs) == ['gain', 'count', 'mode', 'on', 'weights']
    assert specs['mode'][1].read_only and specs['gain'][1].unit == '1/s'


def test_check_scalar_and_range_text():
    assert check_scalar('x', 2, lo=0, hi=2) == 2.0
    assert range_text(0, 1, lo_open=True) == '(0, 1]' and range_text(hi=1) == '<= 1'
    with pytest.raises(ParameterError, match=r'x must be < 2; found 2.0 \(allowed: \[0, 2\)\)'):
        check_scalar('x', 2, lo=0, hi=2, hi_open=True)


def test_a_subnormal_is_refused_in_every_range_and_zero_is_not():
    """1e-310 and 5e-324 cannot be divided by (and rcl cannot read them): issue 21 item 3."""
    for value in (1e-310, -5e-324, 5e-324):
        with pytest.raises(ParameterError, match='must be 0 or at least 2.2250738585072014e-308'):
            check_scalar('eps_p', value, lo=0.0, lo_open=True, hi=1.0)
    assert check_scalar('x', 0.0, lo=0.0) == 0.0
    assert check_scalar('x', 2.2250738585072014e-308, lo=0.0) > 0.0


def test_coerce_value_is_the_supervisors_and_the_nodes_conversion():
    assert coerce_value(0.5, '1e3') == 1000.0 and coerce_value(0.5, 3) == 3.0
    assert coerce_value(0.5, '1e-310') == 1e-310  # converted, then refused by the range check
    assert coerce_value(0.5, 'fast') == 'fast'  # left for the type check
    assert coerce_value((0.1, 0.2), [1, '2e0']) == [1.0, 2.0]
    assert coerce_value(('a',), ['1e3']) == ['1e3']  # a text list stays text
    assert coerce_value('', 1) == '1' and coerce_value(True, 1) == 1
