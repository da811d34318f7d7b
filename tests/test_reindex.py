"""
``reindex``: a bag whose recorder was SIGKILLed becomes complete for every reader (issue 11.7).

Real processes: the recorder records the synthetic graph publisher over DDS and is killed mid-run;
the ``reindex`` executable repairs the bag; rosbags (Reader, AnyReader), mcap_ros2 and mcap's
indexed reader then read it and are compared with what mcap's stream reader sees in the killed
file.
"""
from __future__ import annotations

from collections import Counter
import re
import shutil
import signal
import struct
import subprocess
import time

from cg_common.interfaces import FIELDS
from cg_recording.bag_reader import BagError
from cg_recording.bag_writer import RESERVE_NAME
from cg_recording.reindex import reindex_bag, ReindexError
from cg_testing.recording import (DT_NS, expected_value, ros_executable, run_publisher,
                                  start_recorder, stop, wait_ready)
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Header, Message, Schema
from mcap.stream_reader import StreamReader
from mcap_ros2.reader import read_ros2_messages
import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_typestore, Stores
import yaml

pytestmark = pytest.mark.graph

N = 4000          # samples the publisher sends (4 s at 1000 samples/s)
RATE_HZ = 1000.0
REINDEX = ros_executable('cg_recording', 'reindex')


def _mcap(bag):
    return next(bag.glob('*.mcap'))


def _stream(path):
    """Return what mcap's stream reader sees up to the cut: header, schemas, channels, messages."""
    header, schemas, channels, messages = None, {}, {}, []
    with open(path, 'rb') as f:
        try:
            for rec in StreamReader(f, validate_crcs=True).records:
                if isinstance(rec, Header):
                    header = rec
                elif isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec
                elif isinstance(rec, Message):
                    messages.append((channels[rec.channel_id].topic, rec.log_time,
                                     rec.publish_time, bytes(rec.data)))
        except (McapError, EOFError, struct.error):
            pass  # the cut
    return header, schemas, channels, messages


def _records(path):
    """(opcode, offset, length) of every complete top-level record."""
    data = path.read_bytes()
    out, pos = [], 8
    while pos + 9 <= len(data):
        opcode, length = struct.unpack_from('<BQ', data, pos)
        if pos + 9 + length > len(data):
            break
        out.append((opcode, pos, 9 + length))
        pos += 9 + length
    return out


def _check_indexes(path) -> None:
    """Check that the summary indexes every chunk of the file and each message in it."""
    data = path.read_bytes()
    with open(path, 'rb') as f:
        summary = make_reader(f).get_summary()
    chunks = [(off, length) for op, off, length in _records(path) if op == 0x06]
    assert [(c.chunk_start_offset, c.chunk_length) for c in summary.chunk_indexes] == chunks
    assert summary.statistics.chunk_count == len(chunks)
    per_channel = Counter()
    for c in summary.chunk_indexes:
        assert c.message_index_offsets, 'each chunk has its message indexes'
        for channel, off in c.message_index_offsets.items():
            opcode, length = struct.unpack_from('<BQ', data, off)
            assert (opcode, struct.unpack_from('<H', data, off + 9)[0]) == (0x07, channel)
            per_channel[channel] += (length - 6) // 16
        end = max(off + 9 + struct.unpack_from('<Q', data, off + 1)[0]
                  for off in c.message_index_offsets.values())
        assert end == c.chunk_start_offset + c.chunk_length + c.message_index_length
    assert dict(per_channel) == dict(summary.statistics.channel_message_counts)


def _wait_for_flushes(path, n_flushes: int, timeout_s: float = 60.0) -> None:
    """Wait until the file grew ``n_flushes`` times (each growth is a finished chunk)."""
    end = time.monotonic() + timeout_s
    while not path.exists() and time.monotonic() < end:
        time.sleep(0.01)
    size, grown = path.stat().st_size, 0
    while grown < n_flushes and time.monotonic() < end:
        time.sleep(0.01)
        if path.stat().st_size > size:
            size, grown = path.stat().st_size, grown + 1
    assert grown >= n_flushes, f'the recorder finished {grown} chunks in {timeout_s} s'


@pytest.fixture(scope='module')
def killed(tmp_path_factory):
    """Record a bag whose recorder is SIGKILLed mid-run after two flushes (kept pristine)."""
    bag = tmp_path_factory.mktemp('killed') / 'bag'
    rec = start_recorder(bag, '-p', 'flush_period_s:=0.5')
    pub = None
    try:
        wait_ready()
        pub = run_publisher(N, RATE_HZ, hold=True)
        _wait_for_flushes(bag / 'bag_0.mcap', 3)  # the header, then two chunks
        rec.kill()
        rec.communicate(timeout=30)
    finally:
        if rec.poll() is None:
            rec.kill()
        if pub is not None:
            pub.kill()
            pub.communicate(timeout=30)
    assert rec.returncode == -signal.SIGKILL
    assert not (bag / 'metadata.yaml').exists()
    assert (bag / RESERVE_NAME).is_file()  # left by the killed recorder
    return bag


@pytest.fixture(scope='module')
def closed(tmp_path_factory):
    """Record a bag the recorder closes cleanly (SIGINT), of several chunks."""
    bag = tmp_path_factory.mktemp('closed') / 'bag'
    rec = start_recorder(bag, '-p', 'flush_period_s:=0.2')  # several chunks
    try:
        wait_ready()
        pub = run_publisher(1000, RATE_HZ)
        out, _ = pub.communicate(timeout=120)
        assert pub.returncode == 0, out
    finally:
        log = stop(rec)
    assert rec.returncode == 0, log
    return bag


def _copy(bag, tmp_path):
    dst = tmp_path / bag.name  # the same name: the file is named after the bag directory
    shutil.copytree(bag, dst)
    return dst


def _run(bag):
    return subprocess.run([REINDEX, str(bag)], capture_output=True, text=True, timeout=120)


def test_a_killed_bag_is_unreadable_by_the_ecosystem(killed):
    """The defect: without reindex, rosbags, mcap's indexed reader and mcap_ros2 all fail."""
    path = _mcap(killed)
    assert _stream(path)[3], 'the killed file holds complete chunks'
    with pytest.raises(Exception, match='metadata'):
        Reader(killed).open()
    with pytest.raises(Exception, match='metadata|magic'):
        with AnyReader([killed], default_typestore=get_typestore(Stores.ROS2_JAZZY)):
            pass
    with open(path, 'rb') as f, pytest.raises(McapError):
        list(make_reader(f).iter_messages())
    with pytest.raises(McapError):
        list(read_ros2_messages(str(path)))


def test_reindex_recovers_every_message_of_the_complete_chunks(killed, tmp_path):
    bag = _copy(killed, tmp_path)
    path = _mcap(bag)
    before = path.read_bytes()
    header, schemas, channels, want = _stream(path)
    assert 0 < len(want) < N * (len(FIELDS) + 1), 'killed mid-run'

    out = _run(bag)
    assert out.returncode == 0, out.stderr
    assert out.stderr == ''
    assert len(out.stdout.splitlines()) == 1
    assert f'recovered {len(want)} messages' in out.stdout
    assert (bag / (path.name + '.orig')).read_bytes() == before  # the original is kept
    assert sorted(p.name for p in bag.iterdir()) == [path.name, path.name + '.orig',
                                                     'metadata.yaml']  # no reserve file left

    # mcap's indexed reader (summary + chunk indexes on a seekable file)
    with open(path, 'rb') as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count == len(want)
        got = [(c.topic, m.log_time, m.publish_time, bytes(m.data))
               for _, c, m in reader.iter_messages(log_time_order=False)]
        assert (reader.get_header().profile, reader.get_header().library) == \
            (header.profile, header.library)
    assert got == want  # the same messages, in the same order
    _check_indexes(path)
    # schemas and channels (incl. offered_qos_profiles) exactly as recorded
    assert {i: (s.name, s.encoding, s.data) for i, s in summary.schemas.items()} == \
        {i: (s.name, s.encoding, s.data) for i, s in schemas.items()}
    assert {i: (c.topic, c.message_encoding, c.schema_id, c.metadata)
            for i, c in summary.channels.items()} == \
        {i: (c.topic, c.message_encoding, c.schema_id, c.metadata) for i, c in channels.items()}

    # rosbags' rosbag2 Reader (metadata.yaml) and AnyReader
    want_raw = Counter((t, log, data) for t, log, _, data in want)
    with Reader(bag) as r:
        assert r.message_count == len(want)
        assert Counter((c.topic, t, bytes(raw)) for c, t, raw in r.messages()) == want_raw
    ts = get_typestore(Stores.ROS2_JAZZY)
    with AnyReader([bag], default_typestore=ts) as r:
        assert Counter((c.topic, t, bytes(raw)) for c, t, raw in r.messages()) == want_raw

    # mcap_ros2 decodes every message; the graph topics carry the published values
    n = 0
    for m in read_ros2_messages(str(path)):
        n += 1
        if m.channel.topic in FIELDS:
            stamp = m.ros_msg.header.stamp.sec * 10 ** 9 + m.ros_msg.header.stamp.nanosec
            assert m.publish_time_ns == stamp
            np.testing.assert_array_equal(
                m.ros_msg.position, [expected_value(m.channel.topic, stamp // DT_NS, i)
                                     for i in range(len(FIELDS[m.channel.topic]))])
    assert n == len(want)

    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['message_count'] == len(want)
    assert {t['topic_metadata']['name']: t['message_count']
            for t in meta['topics_with_message_count']} == dict(Counter(t for t, *_ in want))
    assert meta['relative_file_paths'] == [path.name]


@pytest.mark.parametrize('where', ['in_the_last_chunk', 'in_its_message_indexes'])
def test_a_cut_trailing_chunk_or_index_is_dropped_and_reported(killed, tmp_path, where):
    """A power cut inside the last chunk drops it; inside its indexes, they are rebuilt."""
    bag = _copy(killed, tmp_path)
    path = _mcap(bag)
    records = _records(path)
    chunks = [(off, length) for op, off, length in records if op == 0x06]
    assert len(chunks) >= 2
    last_off, last_len = chunks[-1]
    cut = last_off + last_len // 2 if where == 'in_the_last_chunk' else last_off + last_len + 20
    with open(path, 'r+b') as f:
        f.truncate(cut)
    size = path.stat().st_size
    want = _stream(path)[3]
    if where == 'in_the_last_chunk':
        kept_end = max(off + length for _, off, length in records if off < last_off)
        n_chunks = len(chunks) - 1
    else:
        kept_end, n_chunks = last_off + last_len, len(chunks)

    result = reindex_bag(bag)
    assert result.action == 'reindexed'
    assert result.messages == len(want)
    assert result.bytes_dropped == size - kept_end
    assert result.chunks == n_chunks
    assert f'dropped {size - kept_end} bytes' in result.summary_line()
    _check_indexes(path)
    with open(path, 'rb') as f:
        got = [(c.topic, m.log_time, m.publish_time, bytes(m.data))
               for _, c, m in make_reader(f).iter_messages(log_time_order=False)]
    assert got == want
    with Reader(bag) as r:
        assert sum(1 for _ in r.messages()) == len(want)


def test_reindexed_metadata_and_summary_are_what_the_recorder_writes(closed, tmp_path):
    """Without its summary and metadata.yaml, a closed bag is rebuilt byte for byte."""
    bag = _copy(closed, tmp_path)
    path = _mcap(bag)
    mcap_bytes, meta_text = path.read_bytes(), (bag / 'metadata.yaml').read_text()
    data = path.read_bytes()
    # cut where close() began: at the rosbag2 Metadata record (opcode 0x0C)
    cut = next(off for op, off, _ in _records(path)
               if op == 0x0C and b'serialized_metadata' in data[off:off + 64])
    with open(path, 'r+b') as f:
        f.truncate(cut)
    (bag / 'metadata.yaml').unlink()

    out = _run(bag)
    assert out.returncode == 0, out.stderr
    assert (bag / 'metadata.yaml').read_text() == meta_text
    assert path.read_bytes() == mcap_bytes


def test_a_complete_bag_needs_nothing(closed, tmp_path):
    bag = _copy(closed, tmp_path)
    path = _mcap(bag)
    stat = path.stat()
    out = _run(bag)
    assert out.returncode == 0, out.stderr
    assert 'nothing to do' in out.stdout and len(out.stdout.splitlines()) == 1
    assert path.stat().st_mtime_ns == stat.st_mtime_ns
    assert sorted(p.name for p in bag.iterdir()) == [path.name, 'metadata.yaml']


def test_only_a_missing_metadata_yaml_is_written(closed, tmp_path):
    bag = _copy(closed, tmp_path)
    path = _mcap(bag)
    meta_text = (bag / 'metadata.yaml').read_text()
    (bag / 'metadata.yaml').unlink()
    stat = path.stat()
    out = _run(bag)
    assert out.returncode == 0, out.stderr
    assert 'wrote the missing metadata.yaml' in out.stdout
    assert (bag / 'metadata.yaml').read_text() == meta_text
    assert path.stat().st_mtime_ns == stat.st_mtime_ns


@pytest.mark.parametrize('corruption', ['chunk_data', 'chunk_time', 'chunk_opcode',
                                        'message_index'])
def test_a_corrupt_chunk_ends_what_is_kept(closed, tmp_path, corruption):
    """
    A bad byte in chunk 2 (its data: CRC; its time fields or opcode; its index) ends the bag.

    What comes before is kept and read alike by every reader; nothing after is trusted.
    """
    bag = _copy(closed, tmp_path)
    path = _mcap(bag)
    (bag / 'metadata.yaml').unlink()
    records = _records(path)
    chunks = [(off, length) for op, off, length in records if op == 0x06]
    assert len(chunks) >= 3
    c2, c2_len = chunks[1]
    with open(path, 'r+b') as f:
        f.truncate(chunks[-1][0])  # no summary: a killed bag
        at = {'chunk_data': c2 + c2_len - 50, 'chunk_time': c2 + 9, 'chunk_opcode': c2,
              'message_index': c2 + c2_len + 9 + 2 + 4 + 3}[corruption]
        f.seek(at)
        byte = f.read(1)[0]
        f.seek(at)
        f.write(bytes([byte ^ (0x0D if corruption == 'chunk_opcode' else 0x55)]))
    first_group_end = max(off + length for _, off, length in records if off < c2)
    result = reindex_bag(bag)
    with open(path, 'rb') as f:
        got = [(c.topic, m.log_time) for _, c, m in make_reader(f).iter_messages()]
    with Reader(bag) as r:
        assert sum(1 for _ in r.messages()) == len(got) == result.messages > 0
    if corruption == 'message_index':  # chunk 2 is kept; its indexes are rebuilt
        assert result.chunks == 2
        assert result.bytes_dropped == chunks[-1][0] - (c2 + c2_len)
    else:
        assert result.chunks == 1
        assert result.bytes_dropped == chunks[-1][0] - first_group_end
    _check_indexes(path)


@pytest.mark.parametrize('case, message', [
    ('empty', 'empty file (0 bytes)'),
    ('random', 'not an MCAP file'),
    ('no_mcap', 'no .mcap file'),
    ('missing', 'no such bag directory'),
    ('a_file', 'not a directory'),
])
def test_unusable_input_is_one_line_and_exit_2(tmp_path, case, message):
    bag = tmp_path / 'bag'
    if case != 'missing':
        bag.mkdir()
    if case == 'empty':
        (bag / 'bag_0.mcap').write_bytes(b'')
    elif case == 'random':
        (bag / 'bag_0.mcap').write_bytes(np.random.default_rng(0).bytes(5000))
    elif case == 'no_mcap':
        (bag / 'notes.txt').write_text('x')
    elif case == 'a_file':
        bag = bag / 'notes.txt'
        bag.write_text('x')
    listing = sorted(p.name for p in tmp_path.rglob('*'))
    out = _run(bag)
    assert out.returncode == 2
    assert out.stdout == ''
    assert len(out.stderr.splitlines()) == 1 and out.stderr.startswith('reindex: ')
    assert message in out.stderr and 'Traceback' not in out.stderr
    assert sorted(p.name for p in tmp_path.rglob('*')) == listing  # nothing written
    with pytest.raises(ReindexError, match=re.escape(message)):
        reindex_bag(bag)


def test_reindex_error_is_a_bag_error():
    assert issubclass(ReindexError, BagError) and issubclass(ReindexError, ValueError)
