"""The recorder node against a synthetic graph publisher in another process, over DDS."""
from __future__ import annotations

from collections import Counter
import signal
import subprocess
import sys
import time

from cg_analysis.analyse import main as analyse_main
from cg_analysis.bag_run import read_bag
from cg_common.interfaces import FIELDS
from cg_recording.msg_definition import message_definition
from cg_testing.recording import (BAD_STAMP_NS, DIAG_EVERY, DT_NS, expected_value, ros_executable,
                                  run_publisher, sample_time_ns, start_recorder, stop, wait_ready)
from mcap.reader import make_reader
from mcap_ros2.reader import read_ros2_messages
import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores
import yaml

pytestmark = pytest.mark.graph

N = 2000          # samples per topic
RATE_HZ = 1000.0  # samples / s: 7 messages each, well above the lock-step graph's rate


def _publish(n: int, **kw) -> str:
    pub = run_publisher(n, RATE_HZ, **kw)
    out, _ = pub.communicate(timeout=120)
    assert pub.returncode == 0, out
    return out


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    bag = tmp_path_factory.mktemp('recorder') / 'bag'
    rec = start_recorder(bag)
    try:
        wait_ready()
        _publish(N)
    finally:
        log = stop(rec, signal.SIGTERM)  # SIGTERM finalizes like SIGINT
    assert rec.returncode == 0, log
    return bag, log


def test_every_published_message_is_recorded(recorded):
    bag, log = recorded
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in meta['topics_with_message_count']}
    for topic in FIELDS:
        assert counts[topic] == N, (topic, counts, log)
    assert counts['/clock'] == N
    # the synthetic /diagnostics plus the recorder's own status messages
    assert counts['/diagnostics'] >= N // DIAG_EVERY
    assert 'bag closed' in log


def test_rosbags_decodes_the_published_values(recorded):
    bag, _ = recorded
    ts = get_typestore(Stores.ROS2_JAZZY)
    got = {t: set() for t in FIELDS}
    with AnyReader([bag], default_typestore=ts) as reader:
        conns = [c for c in reader.connections if c.topic in FIELDS]
        for conn, _, raw in reader.messages(conns):
            msg = reader.deserialize(raw, conn.msgtype)
            k = (msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec) // DT_NS
            assert list(msg.name) == list(FIELDS[conn.topic])
            np.testing.assert_array_equal(msg.position, [expected_value(conn.topic, k, i)
                                                         for i in range(len(msg.name))])
            got[conn.topic].add(k)
        for conn in reader.connections:
            assert conn.digest.startswith('RIHS01_')
    assert all(ks == set(range(N)) for ks in got.values())


def test_mcap_ros2_decodes_and_publish_time_is_the_stamp(recorded):
    bag, _ = recorded
    n = 0
    for m in read_ros2_messages(str(next(bag.glob('*.mcap')))):
        if m.channel.topic in FIELDS:
            stamp = m.ros_msg.header.stamp.sec * 10 ** 9 + m.ros_msg.header.stamp.nanosec
            assert m.publish_time_ns == stamp
            k = stamp // DT_NS
            assert list(m.ros_msg.position) == [expected_value(m.channel.topic, k, i)
                                                for i in range(len(m.ros_msg.name))]
            n += 1
        elif m.channel.topic == '/clock':
            assert m.publish_time_ns == m.ros_msg.clock.sec * 10 ** 9 + m.ros_msg.clock.nanosec
    assert n == N * len(FIELDS)


def test_schemas_and_channels_are_rosbag2s(recorded):
    bag, _ = recorded
    with open(next(bag.glob('*.mcap')), 'rb') as f:
        reader = make_reader(f)
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
    for schema in summary.schemas.values():
        assert (schema.encoding, schema.data.decode()) == message_definition(schema.name)
    for ch in summary.channels.values():
        assert set(ch.metadata) == {'offered_qos_profiles', 'topic_type_hash'}
        if ch.topic in FIELDS:
            # what DDS discovery reports of the publisher (history and depth are not sent,
            # so rosbag2 too records 'unknown' and 0 for them)
            offer = yaml.safe_load(ch.metadata['offered_qos_profiles'])[0]
            assert (offer['reliability'], offer['durability']) == ('reliable', 'volatile')
    log_times = [m.log_time for _, _, m in make_reader(
        open(next(bag.glob('*.mcap')), 'rb')).iter_messages(topics=['/plant/state'])]
    assert log_times == sorted(log_times) and log_times[0] > 10 ** 18  # wall clock, ns


def test_without_batch_take_the_executor_delivers_every_message(tmp_path):
    """batch_take false: no take_serialized, every message through the callback (public API)."""
    bag = tmp_path / 'executor'
    rec = start_recorder(bag, '-p', 'batch_take:=false')
    n = 300
    try:
        wait_ready()
        pub = run_publisher(n, 100.0)  # 700 msg/s, well within the executor's few thousand
        out, _ = pub.communicate(timeout=120)
        assert pub.returncode == 0, out
    finally:
        log = stop(rec)
    assert rec.returncode == 0, log
    assert 'every message through the executor' in log
    counts = read_bag(bag).info.counts
    assert all(counts[t] == n for t in [*FIELDS, '/clock']), counts


def test_sigkill_leaves_a_readable_bag_and_the_analysis_says_so(tmp_path, capsys):
    bag = tmp_path / 'killed'
    rec = start_recorder(bag, '-p', 'flush_period_s:=0.5')
    try:
        wait_ready()
        _publish(1000)
        time.sleep(2.0)  # > flush period: the chunks are on disk
    finally:
        rec.kill()
        rec.communicate(timeout=30)
    assert not (bag / 'metadata.yaml').exists()
    run = read_bag(bag)
    assert not run.info.closed_cleanly
    assert any('not closed cleanly' in n for n in run.info.notices)
    assert run.info.counts['/plant/state'] == 1000
    assert analyse_main([str(bag), '--no-fig2', '--out', str(tmp_path / 'analysis')]) == 0
    assert 'not closed cleanly' in capsys.readouterr().err
    assert 'not closed cleanly' in (tmp_path / 'analysis' / 'metrics.md').read_text()


def test_sim_time_log_times_and_metadata_are_the_simulated_span(tmp_path):
    """
    With use_sim_time, metadata.yaml says what ``ros2 bag record --use-sim-time`` would (11.12).

    The simulation clock starts at T0 = 100 s; messages arrive before the first /clock (the
    recorder's own 'ready' status, the publisher's --pre-clock diagnostics) and one /reference
    sample carries a stamp 10^5 s ahead. starting_time must be T0 and duration the simulated
    span (N - 1) dt = last - first log time, within one sample; every message is kept.
    """
    n, t0_s = 1000, 100.0
    bag = tmp_path / 'sim'
    rec = start_recorder(bag, '-p', 'use_sim_time:=true')
    try:
        wait_ready()
        pub = run_publisher(n, 500.0, t0_s=t0_s, pre_clock=3, bad_stamp=True)
        out, _ = pub.communicate(timeout=120)
        assert pub.returncode == 0, out
    finally:
        log = stop(rec)
    assert rec.returncode == 0, log
    first, last = sample_time_ns(0, t0_s), sample_time_ns(n - 1, t0_s)
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    start = meta['starting_time']['nanoseconds_since_epoch']
    duration = meta['duration']['nanoseconds']
    with open(next(bag.glob('*.mcap')), 'rb') as f:
        reader = make_reader(f)
        stats = reader.get_summary().statistics
        msgs = [(c.topic, m.log_time, m.publish_time, m.data)
                for _, c, m in reader.iter_messages(log_time_order=False)]
    log_times = [lt for _, lt, _, _ in msgs]
    assert (stats.message_start_time, stats.message_end_time) == (min(log_times),
                                                                  max(log_times))
    assert start == min(log_times) and duration == max(log_times) - min(log_times)
    assert start == first, (start, first)  # not 0: nothing is logged before the first /clock
    assert abs(duration - (last - first)) <= DT_NS, duration  # not 10^5 s
    counts = Counter(t for t, *_ in msgs)
    assert all(counts[t] == n for t in FIELDS if t != '/reference')
    assert counts['/reference'] == n + 1 and counts['/clock'] == n
    early = [m for m in msgs if m[0] == '/diagnostics' and b'before clock' in m[3]]
    assert len(early) == 3 and all(lt == first for _, lt, _, _ in early)  # kept, at T0
    bad = [m for m in msgs if m[2] == sample_time_ns(n // 2, t0_s) + BAD_STAMP_NS]
    assert len(bad) == 1 and first <= bad[0][1] <= last  # recorded, but its stamp not trusted


def test_missing_output_dir_is_a_clear_error():
    out = subprocess.run([ros_executable('cg_recording', 'recorder')], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 2
    assert 'output_dir is required' in out.stderr


def test_recorder_runs_as_a_module_too():
    out = subprocess.run([sys.executable, '-m', 'cg_recording.recorder_node', '--ros-args', '-p',
                          'compression:=brotli', '-p', 'output_dir:=/nonexistent/x/y'],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert "compression must be one of ['none', 'zstd', 'lz4']; found 'brotli'" in out.stderr
