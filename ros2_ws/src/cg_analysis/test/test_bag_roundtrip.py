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

"""BagWriter bags read back by independent readers (rosbags, mcap_ros2) and by bag_reader."""
from __future__ import annotations

from pathlib import Path
import shutil

from cg_analysis.bag_run import read_bag
from cg_common.cdr_vector import decode_joint_state
from cg_common.interfaces import FIELDS
from cg_recording.bag_reader import BagError
from cg_recording.bag_writer import BagWriter, BagWriterError, OfferedQos
from cg_recording.msg_definition import message_definition
from mcap.reader import make_reader
from mcap_ros2.reader import read_ros2_messages
import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores
import yaml

TS = get_typestore(Stores.ROS2_JAZZY)
JS = 'sensor_msgs/msg/JointState'
N = 300


def joint_state(t_ns: int, names, values) -> bytes:
    """CDR bytes of a JointState, serialized by rosbags (independent of our code)."""
    T = TS.types
    msg = T[JS](header=T['std_msgs/msg/Header'](
        stamp=T['builtin_interfaces/msg/Time'](sec=t_ns // 10 ** 9, nanosec=t_ns % 10 ** 9),
        frame_id=''), name=list(names), position=np.asarray(values, dtype=float),
        velocity=np.array([], dtype=float), effort=np.array([], dtype=float))
    return bytes(TS.serialize_cdr(msg, JS))


def value(topic: str, k: int, i: int) -> float:
    return np.cos(0.01 * k + i) * (1 + len(topic))


def write_graph_bag(bag_dir: Path, n: int = N, **options) -> None:
    """Write a synthetic bag with every graph topic (n samples, 1 ms apart), plus /clock."""
    qos = [OfferedQos(depth=1000, durability='transient_local')]
    with BagWriter(bag_dir, **options) as w:
        for topic in FIELDS:
            w.add_topic(topic, JS, qos)
        w.add_topic('/clock', 'rosgraph_msgs/msg/Clock', qos)
        for k in range(n):
            t_ns = k * 1_000_000
            clock = TS.types['rosgraph_msgs/msg/Clock'](
                clock=TS.types['builtin_interfaces/msg/Time'](sec=0, nanosec=t_ns))
            w.write('/clock', bytes(TS.serialize_cdr(clock, 'rosgraph_msgs/msg/Clock')),
                    5 + t_ns, t_ns)
            for topic, fields in FIELDS.items():
                w.write(topic, joint_state(t_ns, fields,
                                           [value(topic, k, i) for i in range(len(fields))]),
                        10 + t_ns, t_ns)


@pytest.fixture(scope='module')
def bag(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp('roundtrip') / 'bag'
    write_graph_bag(path, chunk_size=16 * 1024)
    return path


def test_layout_is_rosbag2s(bag):
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
    assert meta['relative_file_paths'] == ['bag_0.mcap']
    assert meta['message_count'] == N * (len(FIELDS) + 1)
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in meta['topics_with_message_count']}
    assert counts == {**{t: N for t in FIELDS}, '/clock': N}
    offer = meta['topics_with_message_count'][0]['topic_metadata']['offered_qos_profiles'][0]
    assert offer['reliability'] == 'reliable' and offer['durability'] == 'transient_local'
    assert offer['deadline'] == {'sec': 9223372036, 'nsec': 854775807}
    with open(bag / 'bag_0.mcap', 'rb') as f:
        reader = make_reader(f)
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        assert summary.statistics.message_count == meta['message_count']
        assert len(summary.chunk_indexes) > 1
        for ch in summary.channels.values():
            assert ch.message_encoding == 'cdr'
            assert set(ch.metadata) == {'offered_qos_profiles', 'topic_type_hash'}
            assert ch.metadata['topic_type_hash'].startswith('RIHS01_')
            assert yaml.safe_load(ch.metadata['offered_qos_profiles'])[0]['depth'] == 1000
        for schema in summary.schemas.values():
            assert schema.encoding == 'ros2msg'
            assert schema.data.decode() == message_definition(schema.name)[1]
        records = list(reader.iter_metadata())
    # rosbag2 reads the 'rosbag2' record; 'cg_bringup.recording' (written first: custom data,
    # distro) lets reindex rebuild metadata.yaml of a bag that was never closed
    assert [r.name for r in records] == ['cg_bringup.recording', 'rosbag2']
    assert yaml.safe_load(records[1].metadata['serialized_metadata']) == meta
    assert yaml.safe_load(records[0].metadata['custom_data']) == meta['custom_data']


def test_rosbags_reads_every_message(bag):
    seen = {}
    with AnyReader([bag], default_typestore=TS) as reader:
        assert {c.topic for c in reader.connections} == set(FIELDS) | {'/clock'}
        for conn, t_log, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == '/clock':
                continue
            k = (msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec) // 1_000_000
            assert t_log == 10 + k * 1_000_000
            assert list(msg.name) == list(FIELDS[conn.topic])
            np.testing.assert_array_equal(
                msg.position, [value(conn.topic, k, i) for i in range(len(msg.name))])
            seen[conn.topic] = seen.get(conn.topic, 0) + 1
    assert seen == {t: N for t in FIELDS}


def test_mcap_ros2_decodes_every_message(bag):
    count = 0
    for m in read_ros2_messages(str(bag / 'bag_0.mcap')):
        if m.channel.topic == '/clock':
            assert m.publish_time_ns == m.ros_msg.clock.sec * 10 ** 9 + m.ros_msg.clock.nanosec
            continue
        stamp = m.ros_msg.header.stamp.sec * 10 ** 9 + m.ros_msg.header.stamp.nanosec
        assert m.publish_time_ns == stamp
        k = stamp // 1_000_000
        assert list(m.ros_msg.position) == [value(m.channel.topic, k, i)
                                            for i in range(len(m.ros_msg.name))]
        count += 1
    assert count == N * len(FIELDS)


def test_direct_joint_state_decoder_agrees_with_rosbags(bag):
    with AnyReader([bag], default_typestore=TS) as reader:
        for conn, _, raw in reader.messages([c for c in reader.connections
                                             if c.topic != '/clock']):
            msg = reader.deserialize(raw, conn.msgtype)
            t_ns, names, pos = decode_joint_state(raw)
            assert t_ns == msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec
            assert [n.decode() for n in names] == list(msg.name)
            np.testing.assert_array_equal(pos, msg.position)


def test_bag_reader_builds_the_run(bag):
    run = read_bag(bag)
    assert run.info.closed_cleanly and not run.info.notices
    res = run.result
    assert len(res) == N
    np.testing.assert_array_equal(res.t, np.arange(N) * 1e-3)
    mrac = list(FIELDS['/mrac/output'])
    np.testing.assert_array_equal(res.K_r, [value('/mrac/output', k, mrac.index('K_r'))
                                            for k in range(N)])
    applied = list(FIELDS['/plant/applied'])
    np.testing.assert_array_equal(res.alpha, [value('/plant/applied', k,
                                                    applied.index('alpha_true'))
                                              for k in range(N)])


def test_writer_refuses_an_existing_directory_and_unknown_topics(tmp_path):
    with pytest.raises(BagWriterError, match='exists already'):
        BagWriter(tmp_path)
    with BagWriter(tmp_path / 'b') as w:
        with pytest.raises(BagWriterError, match="topic '/nope' was not added"):
            w.write('/nope', b'', 0, 0)


def test_truncated_bag_is_read_up_to_the_last_chunk_with_a_notice(tmp_path, bag):
    cut = tmp_path / 'cut'
    cut.mkdir()
    data = (bag / 'bag_0.mcap').read_bytes()
    (cut / 'cut_0.mcap').write_bytes(data[:len(data) // 2])  # mid-file: no summary, no footer
    run = read_bag(cut)
    assert not run.info.closed_cleanly
    assert any('not closed cleanly' in n for n in run.info.notices)
    assert 0 < len(run.result) < N


@pytest.mark.parametrize('content, problem', [
    (b'', 'not an MCAP file'),
    (b'garbage that is not an mcap file at all', 'not an MCAP file'),
])
def test_bad_files_raise_naming_the_file(tmp_path, content, problem):
    path = tmp_path / 'bad.mcap'
    path.write_bytes(content)
    with pytest.raises(BagError, match=f'{path}.*{problem}'):
        read_bag(path)


def test_corrupt_chunk_raises(tmp_path, bag):
    broken = tmp_path / 'broken.mcap'
    data = bytearray((bag / 'bag_0.mcap').read_bytes())
    middle = len(data) // 3
    data[middle:middle + 64] = bytes(64)  # zero a piece of a chunk
    broken.write_bytes(bytes(data))
    with pytest.raises(BagError, match=f'{broken}.*(corrupt|not closed)'):
        read_bag(broken)


def test_bag_directory_problems_are_named(tmp_path, bag):
    with pytest.raises(BagError, match='no such bag'):
        read_bag(tmp_path / 'missing')
    copy = tmp_path / 'copy'
    shutil.copytree(bag, copy)
    (copy / 'bag_0.mcap').unlink()
    with pytest.raises(BagError, match='bag_0.mcap, which does not exist'):
        read_bag(copy)
    (copy / 'metadata.yaml').write_text('not: [valid')
    with pytest.raises(BagError, match='metadata.yaml: not a rosbag2 metadata file'):
        read_bag(copy)
