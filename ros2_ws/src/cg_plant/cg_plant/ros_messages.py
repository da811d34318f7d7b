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
Messages <-> numpy at the node boundary: stamped JointState named vectors, stamps, diagnostics.

A sample travels as sensor_msgs/JointState with ``name`` = ``interfaces.FIELDS[topic]`` and
``position`` = the values (SI units), ``header.stamp`` = its simulation time t_k = k * dt_ns.
``read_vector`` rejects a message whose names or length differ from the topic's fields or whose
values are NaN/inf, raising ``MessageError`` (the node counts it and holds the last good value).
"""
from __future__ import annotations

import math
from typing import Iterable, Sequence

from builtin_interfaces.msg import Time
from cg_plant.interfaces import FIELDS
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Header

__all__ = ['MessageError', 'VectorWriter', 'diagnostic_array', 'ns_to_stamp', 'read_vector',
           'stamp_to_ns']

_NS = 1_000_000_000


class MessageError(ValueError):
    """A received message does not hold the topic's named, finite fields."""


def ns_to_stamp(t_ns: int) -> Time:
    """builtin_interfaces/Time for an integer time in ns (>= 0)."""
    t_ns = int(t_ns)
    return Time(sec=t_ns // _NS, nanosec=t_ns % _NS)


def stamp_to_ns(stamp: Time) -> int:
    """Integer ns of a builtin_interfaces/Time."""
    return int(stamp.sec) * _NS + int(stamp.nanosec)


class VectorWriter:
    """Fills one reusable JointState for ``topic`` (names set once, values + stamp per sample)."""

    def __init__(self, topic: str) -> None:
        self.topic = topic
        self.fields = FIELDS[topic]
        self.msg = JointState()
        self.msg.name = list(self.fields)

    def fill(self, t_ns: int, values: Sequence[float]) -> JointState:
        """Return the message stamped ``t_ns`` holding ``values`` (one per field, in order)."""
        if len(values) != len(self.fields):
            raise MessageError(f'{self.topic} takes {len(self.fields)} values {self.fields}; '
                               f'given {len(values)}')
        t_ns = int(t_ns)
        self.msg.header.stamp.sec = t_ns // _NS
        self.msg.header.stamp.nanosec = t_ns % _NS
        self.msg.position = [float(v) for v in values]
        return self.msg


def read_vector(topic: str, msg: JointState) -> np.ndarray:
    """
    Return the values of a named-vector JointState on ``topic``; raise if malformed.

    Returns
    -------
    numpy.ndarray, shape (len(FIELDS[topic]),)

    """
    fields = FIELDS[topic]
    values = msg.position
    if len(values) != len(fields):
        raise MessageError(f'{topic}: expected {len(fields)} values {list(fields)}; '
                           f'found {len(values)}')
    if len(msg.name) != len(fields) or tuple(msg.name) != fields:
        raise MessageError(f'{topic}: expected names {list(fields)}; found {list(msg.name)}')
    arr = np.array(values, dtype=float)
    if not np.isfinite(arr).all():
        raise MessageError(f'{topic}: non-finite value(s) {arr.tolist()}')
    return arr


def _text(value: object) -> str:
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)
    return str(value)


def diagnostic_array(t_ns: int, name: str, level: bytes, message: str,
                     values: Iterable[tuple[str, object]] = (),
                     hardware_id: str = 'cg_mrac') -> DiagnosticArray:
    """Build a DiagnosticArray with one status (``level``: DiagnosticStatus.OK/WARN/ERROR)."""
    status = DiagnosticStatus(level=level, name=name, message=message,
                              hardware_id=hardware_id,
                              values=[KeyValue(key=k, value=_text(v)) for k, v in values])
    return DiagnosticArray(header=Header(stamp=ns_to_stamp(t_ns)), status=[status])
