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

"""The hand-written JointState CDR codec against rclpy's own (de)serialisation."""
import math
import struct

from cg_common.cdr_vector import (decode_joint_state, encode_joint_state, encode_time_message,
                                  MAX_FRAME_ID, max_sample_size, MessageError, PositionReader,
                                  read_frame_id, read_stamp, shown_names, VectorCodec)
from cg_common.interfaces import FIELDS
from cg_common.ros_messages import read_vector, VectorWriter
from hypothesis import given, settings, strategies as st
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

NS = 1_000_000_000
# CDR strings end at the first NUL, so ROS strings cannot hold one.
text_st = st.text(st.characters(blacklist_characters='\x00', blacklist_categories=('Cs',)),
                  max_size=12)
names_st = st.lists(text_st, min_size=0, max_size=9)
finite = st.floats(allow_nan=False, allow_infinity=False)


def rclpy_bytes(t_ns, names, values, frame_id='', velocity=(), effort=()):
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, NS)
    msg.header.frame_id = frame_id
    msg.name = list(names)
    msg.position = list(values)
    msg.velocity = list(velocity)
    msg.effort = list(effort)
    return serialize_message(msg)


@settings(max_examples=200, deadline=None)
@given(names=names_st, t_ns=st.integers(0, 2 ** 31 * NS - 1), data=st.data())
def test_encode_is_read_back_by_rclpy(names, t_ns, data):
    values = data.draw(st.lists(finite, min_size=len(names), max_size=len(names)))
    msg = deserialize_message(encode_joint_state(t_ns, names, values), JointState)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == divmod(t_ns, NS)
    assert msg.header.frame_id == ''
    assert list(msg.name) == names
    assert list(msg.position) == values
    assert len(msg.velocity) == len(msg.effort) == 0


@settings(max_examples=200, deadline=None)
@given(names=names_st, t_ns=st.integers(0, 2 ** 31 * NS - 1), frame=text_st,
       extra=st.lists(finite, max_size=3), data=st.data())
def test_decode_reads_what_rclpy_writes(names, t_ns, frame, extra, data):
    """Whatever rclpy serialises (frame_id, velocity, effort, padding bytes) is parsed right."""
    values = data.draw(st.lists(finite, min_size=len(names), max_size=len(names)))
    raw = rclpy_bytes(t_ns, names, values, frame, extra, extra[::-1])
    got_t, got_names, got_values = decode_joint_state(raw)
    assert got_t == t_ns
    assert got_names == tuple(n.encode() for n in names)
    assert list(got_values) == values
    # A codec takes velocity and effort as JointState defines them: empty or one per name.
    same = data.draw(st.lists(finite, min_size=len(names), max_size=len(names)))
    raw = rclpy_bytes(t_ns, names, values, frame, same, same[::-1])
    assert VectorCodec(names).decode(raw) == (t_ns, tuple(values))
    assert VectorCodec(names).decode(rclpy_bytes(t_ns, names, values, frame, (), same)) == (
        t_ns, tuple(values))


def test_big_endian_cdr_is_parsed():
    body = struct.pack('>iI', 3, 5) + struct.pack('>I', 1) + b'\x00\x00\x00\x00'
    body += struct.pack('>I', 1) + struct.pack('>I', 2) + b'u\x00' + b'\x00\x00'
    body += struct.pack('>I', 1) + struct.pack('>d', 2.5)  # count at 28, value 8-aligned at 32
    body += struct.pack('>II', 0, 0)
    assert decode_joint_state(b'\x00\x00\x00\x00' + body) == (3 * NS + 5, (b'u',), (2.5,))


def test_every_topic_round_trips_through_the_writer_and_reader():
    for topic, fields in FIELDS.items():
        values = [0.5 + i for i in range(len(fields))]
        data = VectorWriter(topic).fill(7 * NS + 3, values)
        t_ns, arr = read_vector(topic, data)
        assert t_ns == 7 * NS + 3 and arr.tolist() == values
        assert list(deserialize_message(data, JointState).name) == list(fields)


def test_time_message_bytes_are_a_clock_message():
    msg = deserialize_message(encode_time_message(12 * NS + 34), Clock)
    assert (msg.clock.sec, msg.clock.nanosec) == (12, 34)


@pytest.mark.parametrize('values, names, match', [
    ([1.0, math.nan], ['alpha', 'q'], 'non-finite'),
    ([1.0, math.inf], ['alpha', 'q'], 'non-finite'),
    ([1.0], ['alpha'], '1 names; expected 2'),
    ([1.0, 2.0], ['q', 'alpha'], 'expected names'),
    ([1.0, 2.0, 3.0], ['alpha', 'q', 'x'], '3 names; expected 2'),
    ([1.0], ['alpha', 'q'], 'position holds 1 values; expected 2'),
    ([], ['alpha', 'q'], 'expected 2 values'),
])
def test_malformed_samples_are_rejected_with_their_stamp(values, names, match):
    raw = rclpy_bytes(5 * NS, names, values)
    with pytest.raises(MessageError, match=match) as info:
        read_vector('/plant/state', raw)
    assert info.value.t_ns == 5 * NS
    assert '/plant/state' in str(info.value)


@pytest.mark.parametrize('cut', [0, 3, 11, 20, 30, 50, 70])
def test_truncated_or_foreign_bytes_raise_message_error(cut):
    raw = rclpy_bytes(1, ['alpha', 'q'], [1.0, 2.0])
    with pytest.raises(MessageError):
        read_vector('/plant/state', raw[:cut])
    with pytest.raises(MessageError, match='encapsulation'):
        decode_joint_state(b'\x00\x07\x00\x00' + raw[4:])
    huge = bytearray(raw)
    struct.pack_into('<I', huge, 20, 2 ** 31)  # name count far past the end
    with pytest.raises(MessageError):
        decode_joint_state(bytes(huge))


def test_encode_checks_its_inputs():
    with pytest.raises(ValueError, match='NUL'):
        VectorCodec(['a\x00b'])
    codec = VectorCodec(['alpha', 'q'])
    with pytest.raises(MessageError, match='2 values'):
        codec.encode(0, [1.0])
    with pytest.raises(MessageError, match='out of range'):
        codec.encode(-1, [1.0, 2.0])
    with pytest.raises(MessageError, match='/reference'):
        VectorWriter('/reference').fill(0, [1.0, 2.0])


def _joint_state(t_ns: int, names: list[str], values: list[float], frame: str = 'run') -> bytes:
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 10 ** 9)
    msg.header.frame_id = frame
    msg.name, msg.position = names, values
    return serialize_message(msg)


def test_read_stamp_reads_the_leading_header_or_time_of_either_byte_order():
    assert read_stamp(_joint_state(12_345_678_901, ['a'], [1.0])) == 12_345_678_901
    assert read_stamp(encode_time_message(7)) == 7
    big = b'\x00\x00\x00\x00' + struct.pack('>iI', -2, 300_000_000)
    assert read_stamp(big) == -2 * 10 ** 9 + 300_000_000
    assert read_stamp(b'\x00\x01\x00\x00') is None


def test_read_frame_id_is_the_run_id_the_codec_wrote():
    assert read_frame_id(VectorCodec(['a'], frame_id='run-7').encode(0, [1.0])) == b'run-7'
    assert read_frame_id(b'\x00\x01') == b''


@given(st.lists(st.floats(allow_nan=False, width=64), min_size=3, max_size=3),
       st.integers(0, 10 ** 12), st.text(st.characters(min_codepoint=32, max_codepoint=0x7ff),
                                         max_size=12))
@settings(max_examples=200, deadline=None)
def test_position_reader_agrees_with_rclpy_on_every_message(values, t_ns, frame):
    reader = PositionReader(['x', 'yy', 'zzz'])
    for k in range(3):  # the first is parsed in full, the others take the fast path
        data = _joint_state(t_ns + k, ['x', 'yy', 'zzz'], values, frame)
        got_t, got = reader.read(data)
        msg = deserialize_message(data, JointState)
        assert got_t == t_ns + k
        assert got.tolist() == list(msg.position)


def test_position_reader_refuses_other_names_even_after_the_fast_path_was_set_up():
    reader = PositionReader(['a', 'b'])
    reader.read(_joint_state(1, ['a', 'b'], [1.0, 2.0]))
    with pytest.raises(MessageError, match=r"holds fields \['a', 'c'\]; expected \['a', 'b'\]"):
        reader.read(_joint_state(2, ['a', 'c'], [1.0, 2.0]))
    with pytest.raises(MessageError):
        reader.read(b'\x00\x01\x00\x00\x01')


def _count_decodes(monkeypatch) -> list:
    """Count the names the parser decodes (bytes(view[...]) of each string)."""
    import cg_common.cdr_vector as cdr
    seen = []
    real = cdr._parse

    def spy(data, n_names=None):
        seen.append(n_names)
        return real(data, n_names)
    monkeypatch.setattr(cdr, '_parse', spy)
    return seen


def test_an_oversized_message_is_refused_from_its_length_with_stamp_and_frame(monkeypatch):
    """20 MB (10^6 names) on /plant/state: refused before any name is read (issue 21 item 1)."""
    names = [f'j{i:07d}' for i in range(1_000_000)]
    raw = encode_joint_state(7 * NS, names, [0.1] * len(names), 'run-00c0ffee')
    seen = _count_decodes(monkeypatch)
    with pytest.raises(MessageError, match=r'bytes: larger than a sample') as info:
        read_vector('/plant/state', raw)
    assert seen == []  # not parsed at all: the length alone decides
    assert (info.value.t_ns, info.value.frame_id) == (7 * NS, 'run-00c0ffee')
    assert len(str(info.value)) < 200
    with pytest.raises(MessageError, match='larger than a sample'):
        PositionReader(FIELDS['/plant/state']).read(raw)
    assert seen == []


def test_another_name_count_is_refused_from_the_sequence_header():
    """A message within the size bound but with 3 names: refused at the count, names unread."""
    raw = encode_joint_state(5, ['a', 'b', 'c'], [1.0, 2.0, 3.0], 'run-1')
    with pytest.raises(MessageError, match='3 names; expected 2') as info:
        VectorCodec(['alpha', 'q']).decode_framed(raw)
    assert (info.value.t_ns, info.value.frame_id) == (5, 'run-1')
    raw = rclpy_bytes(5, ['alpha', 'q'], [1.0, 2.0], 'run-1', velocity=[1.0])
    with pytest.raises(MessageError, match='velocity holds 1 values; expected 2'):
        VectorCodec(['alpha', 'q']).decode(raw)


def test_max_sample_size_bounds_every_well_formed_sample():
    """The largest frame_id, velocity and effort as long as position: still within the bound."""
    for topic, fields in FIELDS.items():
        n = len(fields)
        raw = rclpy_bytes(2 ** 31 * NS - 1, fields, [1.0] * n, 'f' * 255, [1.0] * n, [1.0] * n)
        assert len(raw) <= max_sample_size(fields), topic
        assert VectorCodec(fields).decode(raw)[1] == (1.0,) * n


def test_a_frame_id_longer_than_the_cap_is_not_read():
    raw = rclpy_bytes(3, ['alpha', 'q'], [1.0, 2.0], 'x' * 10_000)
    with pytest.raises(MessageError) as info:
        VectorCodec(['alpha', 'q']).decode_framed(raw)
    assert info.value.frame_id is None and info.value.t_ns == 3
    assert read_frame_id(raw) == b'x' * (MAX_FRAME_ID)


def test_error_texts_list_few_names_and_cut_long_ones():
    text = shown_names([f'name{i}' for i in range(100)] + ['y' * 1000])
    assert text.endswith('... (101 in all)]') and len(text) < 150
    assert shown_names(['z' * 100]) == "['" + 'z' * 32 + "...']"
