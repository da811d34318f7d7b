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
The graph's nodes publish and take these in serialised form (``cdr_vector``: rclpy publishes
``bytes`` and hands ``bytes`` to ``raw=True`` subscriptions), which skips rclpy's conversions
between Python objects and C structs, the larger part of a node's CPU per step. On the wire they
are ordinary JointState messages: any ROS tool reads and sends them.
``read_vector`` rejects a message whose names or length differ from the topic's fields or whose
values are NaN/inf, raising ``MessageError`` (the node counts it and holds the last good value).
"""
from __future__ import annotations

import math
from typing import Iterable, Sequence

from builtin_interfaces.msg import Time
from cg_common.cdr_vector import MessageError, VectorCodec
from cg_common.interfaces import FIELDS
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import numpy as np
from std_msgs.msg import Header

__all__ = ['MessageError', 'VectorWriter', 'diagnostic_array', 'ns_to_stamp', 'read_sample',
           'read_vector', 'stamp_to_ns']

_NS = 1_000_000_000
_CODECS = {topic: VectorCodec(fields) for topic, fields in FIELDS.items()}


def ns_to_stamp(t_ns: int) -> Time:
    """builtin_interfaces/Time for an integer time in ns (>= 0)."""
    t_ns = int(t_ns)
    return Time(sec=t_ns // _NS, nanosec=t_ns % _NS)


def stamp_to_ns(stamp: Time) -> int:
    """Integer ns of a builtin_interfaces/Time."""
    return int(stamp.sec) * _NS + int(stamp.nanosec)


class VectorWriter:
    """
    Serialises the samples of ``topic``: ``fill`` returns the JointState bytes to publish.

    ``frame_id`` is the run id every sample carries in header.frame_id (``run_source``).
    """

    def __init__(self, topic: str, frame_id: str = '') -> None:
        self.topic = topic
        self.fields = FIELDS[topic]
        self._codec = VectorCodec(self.fields, frame_id)

    @property
    def frame_id(self) -> str:
        """Return the run id the samples carry in header.frame_id."""
        return self._codec.frame_id

    def set_frame_id(self, frame_id: str) -> None:
        """Write ``frame_id`` into the samples from now on (a controller adopted a run id)."""
        if frame_id != self._codec.frame_id:
            self._codec = VectorCodec(self.fields, frame_id)

    def fill(self, t_ns: int, values: Sequence[float]) -> bytes:
        """Return the serialised sample stamped ``t_ns`` holding ``values`` (one per field)."""
        try:
            return self._codec.encode(t_ns, values)
        except MessageError as err:
            raise MessageError(f'{self.topic}: {err}') from None


def read_vector(topic: str, data: bytes) -> tuple[int, np.ndarray]:
    """
    Return ``(t_ns, values)`` of a serialised named-vector JointState on ``topic``.

    Returns
    -------
    t_ns : int
        The sample's stamp (ns).
    values : numpy.ndarray, shape (len(FIELDS[topic]),)

    Raises
    ------
    MessageError
        Not a JointState, other names or length than ``FIELDS[topic]``, or a NaN/inf value;
        ``err.t_ns`` holds the stamp when it could be read.

    """
    try:
        t_ns, values = _CODECS[topic].decode(data)
    except MessageError as err:
        raise MessageError(f'{topic}: {err}', err.t_ns, err.frame_id) from None
    return t_ns, np.array(values, dtype=float)


def read_sample(topic: str, data: bytes) -> tuple[int, str, np.ndarray]:
    """
    Return ``(t_ns, frame_id, values)`` of a serialised named vector on ``topic``.

    As ``read_vector``, plus the header.frame_id (the sender's run id); a ``MessageError``
    carries ``t_ns`` and ``frame_id`` when the bytes got that far.
    """
    try:
        t_ns, frame_id, values = _CODECS[topic].decode_framed(data)
    except MessageError as err:
        raise MessageError(f'{topic}: {err}', err.t_ns, err.frame_id) from None
    return t_ns, frame_id, np.array(values, dtype=float)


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
