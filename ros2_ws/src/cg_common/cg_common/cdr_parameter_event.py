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

"""An rcl_interfaces/ParameterEvent as exact CDR bytes, written without rclpy."""
from __future__ import annotations

import struct

__all__ = ['CdrWriter', 'parameter_event_cdr']


class CdrWriter:
    """
    Little-endian plain CDR (XCDR1), alignment relative to the 4-byte encapsulation header.

    The wire format of ``cg_common.cdr_vector``, written field by field; padding is zero.
    """

    def __init__(self) -> None:
        self.buf = bytearray(b'\x00\x01\x00\x00')

    def put(self, fmt: str, *values) -> None:
        """Append ``values`` packed as ``struct`` format ``fmt``, aligned to its last item."""
        size = struct.calcsize(fmt[-1])
        self.buf += bytes(-(len(self.buf) - 4) % size)
        self.buf += struct.pack('<' + fmt, *values)

    def string(self, text: str) -> None:
        """Append a CDR string: length (with the NUL), UTF-8 bytes, NUL."""
        data = text.encode('utf-8') + b'\x00'
        self.put('I', len(data))
        self.buf += data

    def sequence(self, kind: str, values) -> None:
        """Append a sequence of ``struct`` kind ``kind`` ('s': strings)."""
        values = list(values)
        self.put('I', len(values))
        if kind == 's':
            for v in values:
                self.string(v)
        elif values:
            self.put(f'{len(values)}{kind}', *values)


def parameter_event_cdr(event) -> bytes:
    """
    CDR bytes of a ParameterEvent (any object with its fields), exact: no trailing bytes.

    rclpy's ``serialize_message`` returns Fast CDR's estimated size, with uninitialised bytes
    after the message (rosbags refuses such a message: "CDR message size mismatch").
    """
    out = CdrWriter()
    out.put('iI', event.stamp.sec, event.stamp.nanosec)
    out.string(event.node)
    for params in (event.new_parameters, event.changed_parameters, event.deleted_parameters):
        out.put('I', len(params))
        for p in params:
            v = p.value
            out.string(p.name)
            out.put('B', v.type)
            out.put('?', bool(v.bool_value))
            out.put('q', v.integer_value)
            out.put('d', v.double_value)
            out.string(v.string_value)
            out.sequence('B', (b if isinstance(b, int) else b[0] for b in v.byte_array_value))
            out.sequence('?', (bool(b) for b in v.bool_array_value))
            out.sequence('q', (int(i) for i in v.integer_array_value))
            out.sequence('d', (float(d) for d in v.double_array_value))
            out.sequence('s', v.string_array_value)
    return bytes(out.buf)
