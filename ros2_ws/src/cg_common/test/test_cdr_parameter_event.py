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

"""The ParameterEvent CDR writer: alignment, zero padding, and rclpy reading it back."""
from __future__ import annotations

import struct

from cg_common.cdr_parameter_event import CdrWriter, parameter_event_cdr


def test_items_align_to_their_size_after_the_encapsulation_header():
    out = CdrWriter()
    out.put('B', 7)
    out.put('d', 1.5)
    assert bytes(out.buf) == b'\x00\x01\x00\x00' + b'\x07' + bytes(7) + struct.pack('<d', 1.5)


def test_strings_and_sequences():
    out = CdrWriter()
    out.string('ab')
    out.sequence('s', ['x'])
    out.sequence('q', [])
    assert bytes(out.buf[4:]) == (struct.pack('<I', 3) + b'ab\x00' + b'\x00'
                                  + struct.pack('<II', 1, 2) + b'x\x00' + bytes(2)
                                  + struct.pack('<I', 0))


def test_rclpy_reads_back_an_event_exactly():
    from rcl_interfaces.msg import Parameter, ParameterEvent, ParameterValue
    from rclpy.serialization import deserialize_message

    event = ParameterEvent(node='/plant', new_parameters=[
        Parameter(name='dt_s', value=ParameterValue(type=3, double_value=0.01)),
        Parameter(name='names', value=ParameterValue(type=9, string_array_value=['a', 'bc'])),
        Parameter(name='bytes', value=ParameterValue(type=5, byte_array_value=[b'\x01']))])
    event.stamp.sec, event.stamp.nanosec = 3, 4
    data = parameter_event_cdr(event)
    assert deserialize_message(data, ParameterEvent) == event
