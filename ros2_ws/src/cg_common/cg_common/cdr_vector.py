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
The graph's named-vector JointState as CDR bytes: encode and decode without rclpy.

Every per-step sample of the graph is a sensor_msgs/JointState whose frame_id is the run id of its
graph (``run_source``), ``name`` = the topic's fields, ``position`` = the values and empty
velocity/effort (``ros_messages``).
Publishing such a message as a Python object costs rclpy a conversion to C and a serialisation,
and receiving one a deserialisation and a conversion to Python (Header, Time, a list of str and
three arrays): most of a node's CPU per step (docs/benchmarks.md). rclpy also publishes ``bytes``
and delivers ``bytes`` to a ``raw=True`` subscription, so the nodes exchange the serialised form
directly: ``VectorCodec.encode`` fills a precomputed byte template (stamp and values only) and
``decode`` parses with ``struct`` and validates as ``ros_messages.read_vector`` does.
This is the project's one CDR reader: the nodes, the recorder and replay (``read_stamp``), and
the bag reader (``PositionReader``, the same parse with a fast path for a topic's repeated
layout) all use it.

Wire format: plain CDR (XCDR1), little endian, encapsulation header ``00 01 00 00``, alignment
relative to the end of that header, as rmw_fastrtps_cpp writes it. ``decode`` parses any
well-formed JointState (big-endian too, a frame_id, non-empty velocity/effort are read past),
and ignores the padding bytes, which Fast CDR does not zero.

Bounded cost per message: a node must not spend on a sample more than the sample can be worth.
A topic's named vector has a known largest size (``max_sample_size``: its names, a frame_id of
at most ``MAX_FRAME_ID`` bytes, velocity and effort as long as position at most), so a codec
rejects a bigger message from its length alone, and a reader that knows how many names to
expect rejects another count from the CDR sequence header, before any string is decoded or any
array copied. The stamp and frame_id are still read (a fixed, small cost), so the node can tell
a neighbour's message from a bad one of its own run. Error texts are capped in length
(``shown_names``).

Over 400 lines: one wire format, its encoder and decoder kept side by side.
"""
from __future__ import annotations

import math
import struct
from typing import Sequence

import numpy as np

__all__ = ['MAX_FRAME_ID', 'MessageError', 'PositionReader', 'VectorCodec', 'decode_joint_state',
           'decode_sample', 'encode_joint_state', 'encode_time_message', 'max_sample_size',
           'read_frame_id', 'read_stamp', 'shown_names']

_NS = 1_000_000_000
_ENCAPSULATION_LE = b'\x00\x01\x00\x00'  # CDR_LE
_ENCAPSULATION_BE = b'\x00\x00\x00\x00'  # CDR_BE
_HEADER = 4  # encapsulation bytes; CDR alignment counts from here
#: The longest header.frame_id read, in bytes with its NUL (a run id takes 13): a longer one is no
#: graph's, and reading it could cost as much as the message.
MAX_FRAME_ID = 256
#: How many names an error text lists, and how many characters of each.
_SHOWN_NAMES, _SHOWN_CHARS = 8, 32


class MessageError(ValueError):
    """
    A received sample is not the topic's named vector of finite values.

    ``t_ns`` is the sample's stamp and ``frame_id`` its header.frame_id when the bytes got that far
    (the node can then check the sender and stand the last good value in for this sample), else
    None.
    """

    def __init__(self, message: str, t_ns: int | None = None,
                 frame_id: str | None = None) -> None:
        super().__init__(message)
        self.t_ns = t_ns
        self.frame_id = frame_id


def shown_names(names: Sequence[bytes | str]) -> str:
    """Return ``names`` as a list for an error text: at most 8 of them, 32 characters each."""
    def one(name: bytes | str) -> str:
        text = name.decode('utf-8', 'replace') if isinstance(name, bytes) else name
        return repr(text if len(text) <= _SHOWN_CHARS else text[:_SHOWN_CHARS] + '...')
    head = ', '.join(one(n) for n in names[:_SHOWN_NAMES])
    more = f', ... ({len(names)} in all)' if len(names) > _SHOWN_NAMES else ''
    return f'[{head}{more}]'


def max_sample_size(names: Sequence[str]) -> int:
    """
    Return the largest CDR size (bytes) of a well-formed JointState named vector of ``names``.

    Its names and positions, a frame_id of at most ``MAX_FRAME_ID`` bytes, velocity and effort
    each empty or as long as position (JointState's rule), every padding at its largest.
    """
    n = len(names)
    strings = sum(4 + len(name.encode('utf-8')) + 1 + 3 for name in names)
    return (_HEADER + 8 + 4 + MAX_FRAME_ID + 3 + 4 + strings
            + 3 * (4 + 4 + 8 * n))


def _pad(offset: int, align: int) -> int:
    """Return ``offset`` (absolute) moved up to the next multiple of ``align`` past the header."""
    rel = offset - _HEADER
    return offset + (-rel) % align


def _stamp_bytes(t_ns: int) -> bytes:
    """Return the little-endian builtin_interfaces/Time (int32 sec, uint32 nanosec) of ``t_ns``."""
    t_ns = int(t_ns)
    if not 0 <= t_ns < (2 ** 31) * _NS:
        raise MessageError(f'stamp {t_ns} ns out of range [0, 2**31 s)')
    return struct.pack('<iI', t_ns // _NS, t_ns % _NS)


def _string(text: str) -> bytes:
    raw = text.encode('utf-8') + b'\x00'
    return struct.pack('<I', len(raw)) + raw


def _strings_block(start: int, texts: Sequence[str]) -> bytes:
    """CDR of ``sequence<string>`` written at absolute offset ``start`` (4-aligned)."""
    out = bytearray(struct.pack('<I', len(texts)))
    for text in texts:
        pos = start + len(out)
        out += b'\x00' * (_pad(pos, 4) - pos)
        out += _string(text)
    return bytes(out)


def encode_joint_state(t_ns: int, names: Sequence[str], values: Sequence[float],
                       frame_id: str = '') -> bytes:
    """
    Serialise a JointState (stamp ``t_ns`` ns, ``frame_id``, ``name``, ``position``) to CDR bytes.

    velocity and effort are empty; padding bytes are zero. ``t_ns`` must be >= 0 and below
    2**31 s.
    """
    return VectorCodec(tuple(names), frame_id).encode(t_ns, values)


class VectorCodec:
    """
    Encode and decode the JointState named vector with fixed ``names`` (see module docstring).

    ``encode`` copies a template made once for these names and this ``frame_id`` (the run id the
    samples carry) and writes the stamp and the values into it, so the cost per message is two
    ``struct.pack_into`` calls. ``decode`` reads any frame_id.
    """

    def __init__(self, names: Sequence[str], frame_id: str = '') -> None:
        self.names = tuple(names)
        self.frame_id = str(frame_id)
        self.n = len(self.names)
        if any('\x00' in name for name in self.names + (self.frame_id,)):
            raise ValueError(f'names {list(self.names)}, frame_id {self.frame_id!r}: a CDR '
                             'string cannot hold a NUL')
        head = bytearray(_ENCAPSULATION_LE + b'\x00' * 8)  # stamp: sec, nanosec
        head += _string(self.frame_id)
        head += b'\x00' * (_pad(len(head), 4) - len(head))
        head += _strings_block(len(head), self.names)
        head += b'\x00' * (_pad(len(head), 4) - len(head))
        head += struct.pack('<I', self.n)
        if self.n:
            head += b'\x00' * (_pad(len(head), 8) - len(head))
        self._values_at = len(head)
        self._template = bytes(head + b'\x00' * (8 * self.n) + struct.pack('<II', 0, 0))
        self._values = struct.Struct(f'<{self.n}d')
        self._names_bytes = tuple(s.encode('utf-8') for s in self.names)
        self.max_size = max_sample_size(self.names)

    def encode(self, t_ns: int, values: Sequence[float]) -> bytes:
        """Return the CDR bytes of the sample stamped ``t_ns`` holding ``values`` (in order)."""
        if len(values) != self.n:
            raise MessageError(f'{self.n} values {list(self.names)} expected; given {len(values)}')
        buf = bytearray(self._template)
        buf[4:12] = _stamp_bytes(t_ns)
        self._values.pack_into(buf, self._values_at, *values)
        return bytes(buf)

    def decode(self, data: bytes) -> tuple[int, tuple[float, ...]]:
        """
        Return ``(t_ns, values)`` of a serialised JointState holding these names and finite values.

        Raises
        ------
        MessageError
            The bytes are not a JointState, or its names or number of values differ from this
            codec's, or a value is NaN/inf (the message says which). A message larger than
            ``max_size`` or with another number of names is refused before its names are read.

        """
        t_ns, _, values = self.decode_framed(data)
        return t_ns, values

    def decode_framed(self, data: bytes) -> tuple[int, str, tuple[float, ...]]:
        """Return ``(t_ns, frame_id, values)``; raises as ``decode`` (with the frame_id)."""
        _refuse_oversized(data, self.names, self.max_size)
        t_ns, frame, names, values, _ = _parse(data, self.n)
        if len(values) != self.n:
            raise MessageError(f'expected {self.n} values {list(self.names)}; found {len(values)}',
                               t_ns, frame)
        if names != self._names_bytes:
            raise MessageError(f'expected names {list(self.names)}; found {shown_names(names)}',
                               t_ns, frame)
        for v in values:
            if not math.isfinite(v):
                raise MessageError(f'non-finite value(s) {list(values)}', t_ns, frame)
        return t_ns, frame, values


def encode_time_message(t_ns: int) -> bytes:
    """Return the CDR of a message whose one field is a builtin_interfaces/Time (e.g. Clock)."""
    return _ENCAPSULATION_LE + _stamp_bytes(t_ns)


def decode_joint_state(data: bytes) -> tuple[int, tuple[bytes, ...], tuple[float, ...]]:
    """
    Parse serialised JointState bytes into ``(t_ns, names (UTF-8 bytes), position)``.

    Velocity and effort are checked for well-formedness and dropped. Raises ``MessageError`` for
    anything that is not a complete JointState.
    """
    t_ns, _, names, position, _ = _parse(data)
    return t_ns, names, position


def _stamp_and_frame(data: bytes) -> tuple[int | None, str | None]:
    """Return the stamp (ns) and frame_id of JointState bytes, each None if unreadable (cheap)."""
    try:
        e, t_ns, frame, _ = _head(memoryview(data), len(data))
    except MessageError as err:
        return err.t_ns, err.frame_id
    return t_ns, frame


def _head(view: memoryview, size: int) -> tuple[str, int | None, str | None, int]:
    """
    Read encapsulation, stamp and frame_id: (byte order, t_ns, frame_id, offset after it).

    t_ns is None for an invalid stamp, frame_id None when longer than ``MAX_FRAME_ID``; raises
    MessageError (with what was read) when the bytes end before.
    """
    if size < 4:
        raise MessageError(f'{size} bytes: too short for a CDR message')
    head = bytes(view[:4])
    if head == _ENCAPSULATION_LE:
        e = '<'
    elif head == _ENCAPSULATION_BE:
        e = '>'
    else:
        raise MessageError(f'unknown CDR encapsulation {head.hex()} (expected plain CDR)')
    if size < 16:
        raise MessageError(f'truncated JointState ({size} bytes)')
    sec, nanosec, flen = struct.unpack_from(e + 'iII', view, 4)
    t_ns = None if sec < 0 or nanosec >= _NS else sec * _NS + nanosec
    if flen == 0 or 16 + flen > size:
        raise MessageError('truncated or malformed header.frame_id', t_ns)
    frame = (bytes(view[16:15 + flen]).decode('utf-8', 'replace') if flen <= MAX_FRAME_ID
             else None)
    return e, t_ns, frame, 16 + flen


def _refuse_oversized(data: bytes, names: Sequence[str], max_size: int) -> None:
    """Raise MessageError for a sample larger than one of ``names`` can be, before parsing."""
    if len(data) > max_size:
        t_ns, frame = _stamp_and_frame(data)
        raise MessageError(f'{len(data)} bytes: larger than a sample of {shown_names(names)} '
                           f'can be ({max_size} bytes)', t_ns, frame)


def _parse(data: bytes, n_names: int | frozenset[int] | None = None
           ) -> tuple[int, str, tuple[bytes, ...], tuple[float, ...], int]:
    """
    Parse JointState bytes: (t_ns, frame_id, names, position, byte offset of position).

    With ``n_names`` (a count, or a set of them), a message with another number of names, or
    with a position, velocity or effort sequence that is neither empty nor as long as its
    names, is refused from the sequence's count, before its contents are read.
    """
    if isinstance(n_names, int):
        n_names = frozenset((n_names,))
    view = memoryview(data)
    size = len(view)
    e, t_ns, frame, pos = _head(view, size)
    try:
        if frame is None:
            raise MessageError(f'header.frame_id longer than {MAX_FRAME_ID} bytes', t_ns)
        pos = _pad(pos, 4)
        (count,) = struct.unpack_from(e + 'I', view, pos)
        pos += 4
        if n_names is not None and count not in n_names:
            expected = ' or '.join(str(n) for n in sorted(n_names))
            raise MessageError(f'{count} names; expected {expected}', t_ns, frame)
        if count > size:
            raise MessageError(f'name count {count} exceeds the message size', t_ns, frame)
        names = []
        for _ in range(count):
            pos = _pad(pos, 4)
            (slen,) = struct.unpack_from(e + 'I', view, pos)
            pos += 4
            if slen == 0 or pos + slen > size:
                raise MessageError('truncated or malformed string in name', t_ns, frame)
            names.append(bytes(view[pos:pos + slen - 1]))
            pos += slen
        arrays = []
        offsets = []
        for which in ('position', 'velocity', 'effort'):
            pos = _pad(pos, 4)
            (count,) = struct.unpack_from(e + 'I', view, pos)
            pos += 4
            if n_names is not None and count not in (0, len(names)):
                raise MessageError(f'{which} holds {count} values; expected {len(names)} '
                                   '(or none)', t_ns, frame)
            if count:
                pos = _pad(pos, 8)
                if pos + 8 * count > size:
                    raise MessageError(f'double sequence of {count} runs past the message end',
                                       t_ns, frame)
                offsets.append(pos)
                arrays.append(struct.unpack_from(f'{e}{count}d', view, pos))
                pos += 8 * count
            else:
                offsets.append(pos)
                arrays.append(())
    except struct.error as err:
        raise MessageError(f'truncated JointState ({size} bytes): {err}', t_ns, frame) from None
    if t_ns is None:
        sec, nanosec = struct.unpack_from(e + 'iI', view, 4)
        raise MessageError(f'invalid stamp sec={sec} nanosec={nanosec}', None, frame)
    return t_ns, frame, tuple(names), arrays[0], offsets[0]


def decode_sample(data: bytes) -> tuple[int, str, tuple[bytes, ...], tuple[float, ...]]:
    """Parse JointState bytes into ``(t_ns, frame_id, names (UTF-8 bytes), position)``."""
    t_ns, frame, names, position, _ = _parse(data)
    return t_ns, frame, names, position


def read_stamp(data: bytes | memoryview) -> int | None:
    """
    Return the leading stamp (ns) of a CDR message starting with a Header / Time, or None.

    Layout: 4-byte encapsulation (byte 1 odd: little endian), then int32 sec, uint32 nanosec.
    Any message type whose first field is a std_msgs/Header or a builtin_interfaces/Time
    (JointState, DiagnosticArray, Clock, ...) has it there.
    """
    if len(data) < 12:
        return None
    order = 'little' if data[1] & 1 else 'big'
    sec = int.from_bytes(data[4:8], order, signed=True)
    nanosec = int.from_bytes(data[8:12], order, signed=False)
    return sec * _NS + nanosec


def read_frame_id(data: bytes) -> bytes:
    """
    Return the raw ``header.frame_id`` of a little-endian CDR message starting with a Header.

    At most ``MAX_FRAME_ID`` bytes are read (a longer one is no graph's run id).
    """
    if len(data) < 16:
        return b''
    (n,) = struct.unpack_from('<I', data, 12)
    return bytes(data[16:16 + min(max(n - 1, 0), MAX_FRAME_ID)])


class PositionReader:
    """
    Read (stamp, position) of the JointStates of one topic and run as a numpy array, fast.

    The graph's messages of one topic and run share frame_id and names, so the bytes between the
    stamp and the positions repeat: when they equal those of the last fully parsed message, the
    positions are read at the same offset (one bytes comparison instead of parsing every name).
    Anything else is parsed in full and checked against ``names`` or one of ``alternatives``
    (e.g. the field names of older bags); ``matched`` is the set the last message held.
    A message too large for these names, or with another number of names, is refused before
    its names are read (module docstring).
    """

    def __init__(self, names: Sequence[str], *alternatives: Sequence[str]) -> None:
        self.names = tuple(names)
        self._accepted = {tuple(n.encode('utf-8') for n in s): tuple(s)
                          for s in (self.names, *alternatives)}
        self._max_size = max(max_sample_size(s) for s in (self.names, *alternatives))
        self._counts = frozenset(len(s) for s in (self.names, *alternatives))
        self.matched: tuple[str, ...] | None = None
        self._prefix = b''
        self._offset = 0
        self._count = 0

    def read(self, data: bytes) -> tuple[int, np.ndarray]:
        """
        Return ``(t_ns, position)`` (a read-only float64 view of ``data``).

        Raises
        ------
        MessageError
            Not a JointState, or it holds other names than ``names`` (or an alternative).

        """
        off = self._offset
        if off and data[1:2] == b'\x01' and len(data) >= off + 8 * self._count \
                and data[12:off] == self._prefix:
            sec, nanosec = struct.unpack_from('<iI', data, 4)
            return sec * _NS + nanosec, np.frombuffer(data, '<f8', self._count, off)
        _refuse_oversized(data, self.names, self._max_size)
        t_ns, frame, names, position, off = _parse(data, self._counts)
        if names not in self._accepted:
            raise MessageError(f'holds fields {shown_names(names)}; expected {list(self.names)}',
                               t_ns, frame)
        self.matched = self._accepted[names]
        if data[1:2] == b'\x01':
            self._prefix, self._offset, self._count = bytes(data[12:off]), off, len(position)
        return t_ns, np.frombuffer(data, '>f8' if data[1:2] == b'\x00' else '<f8',
                                   len(position), off)
