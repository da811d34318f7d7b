"""
Bad input to the real ``replay`` executable: one clear line on stderr, a documented exit code.

Exit codes (cg_recording.replay_node): 2 bad option / bag / topic, 3 no subscriber or lock-step
consumer within --wait-timeout-s, 4 a lock-step answer missing (tests/test_replay.py).
"""
from __future__ import annotations

import os
from pathlib import Path
import subprocess

from cg_common.interfaces import FIELDS
from cg_recording.bag_writer import BagWriter, OfferedQos
from cg_testing.recording import ros_executable
from mcap.reader import make_reader
import pytest
from synthetic_bags import joint_state, JS

N = 400


@pytest.fixture(scope='module')
def bag(tmp_path_factory) -> Path:
    """Write a small complete graph bag with BagWriter, of several zstd chunks."""
    path = tmp_path_factory.mktemp('replay_cli') / 'bag'
    with BagWriter(path, chunk_size=4096) as w:
        for topic in FIELDS:
            w.add_topic(topic, JS, [OfferedQos(depth=1000)])
        for k in range(N):
            t_ns = k * 10_000_000
            for topic, fields in FIELDS.items():
                w.write(topic, joint_state(t_ns, fields, [0.001 * k + i for i in
                                                          range(len(fields))]), t_ns, t_ns)
    return path


def run_replay(*args: str, timeout_s: float = 60.0) -> subprocess.CompletedProcess:
    return subprocess.run([ros_executable('cg_recording', 'replay'), *args], capture_output=True,
                          text=True, timeout=timeout_s, env=dict(os.environ))


def one_line_error(proc: subprocess.CompletedProcess, code: int) -> str:
    """Assert exit ``code``, exactly one stderr line, no traceback; return that line."""
    assert proc.returncode == code, (proc.returncode, proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert 'Traceback' not in proc.stderr + proc.stdout
    assert lines[0].startswith('replay: error: '), lines[0]
    return lines[0]


def test_a_zero_byte_mcap_is_one_line_exit_2(tmp_path):
    empty = tmp_path / 'empty.mcap'
    empty.write_bytes(b'')
    line = one_line_error(run_replay(str(empty)), 2)
    assert str(empty) in line and 'not an MCAP file' in line


def test_a_random_file_is_one_line_exit_2(tmp_path):
    junk = tmp_path / 'junk.mcap'
    junk.write_bytes(os.urandom(4096))
    line = one_line_error(run_replay(str(junk)), 2)
    assert str(junk) in line and 'not an MCAP file' in line


def test_a_corrupt_chunk_is_one_line_exit_2_and_nothing_is_sent(bag, tmp_path):
    data = bytearray(next(bag.glob('*.mcap')).read_bytes())
    with open(next(bag.glob('*.mcap')), 'rb') as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    assert len(chunks) > 3
    at = chunks[2].chunk_start_offset + chunks[2].chunk_length // 2  # inside its zstd data
    data[at:at + 16] = bytes(b ^ 0xFF for b in data[at:at + 16])
    broken = tmp_path / 'broken.mcap'
    broken.write_bytes(bytes(data))
    proc = run_replay(str(broken), '--rate', '0')
    line = one_line_error(proc, 2)
    assert str(broken) in line and 'corrupt' in line
    assert 'sent' not in proc.stdout  # the whole file is checked before anything is published


def test_no_subscriber_within_the_timeout_is_exit_3(bag):
    proc = run_replay(str(bag), '--topics', '/plant/state', '--wait-subscribers', '1',
                      '--wait-timeout-s', '2')
    line = one_line_error(proc, 3)
    assert "no 1 subscriber(s) on ['/plant/state'] within 2 s" in line
    assert 'sent 0 messages' in proc.stdout


def test_a_lockstep_consumer_that_is_not_there_is_exit_3(bag):
    proc = run_replay(str(bag), '--topics', '/plant/state', '/reference', '--lockstep',
                      '/nobody/output', '--wait-timeout-s', '2')
    line = one_line_error(proc, 3)
    assert 'no publisher of /nobody/output within 2 s' in line


@pytest.mark.parametrize('args, text', [
    (['--rate', 'nan'], '--rate must be a finite number >= 0'),
    (['--rate', 'inf'], '--rate must be a finite number >= 0'),
    (['--rate', '-1'], '--rate must be a finite number >= 0'),
    (['--rate', 'fast'], "argument --rate: invalid float value: 'fast'"),
    (['--clock', '-5'], '--clock must be a finite rate >= 0 Hz'),
    (['--clock', 'nan'], '--clock must be a finite rate >= 0 Hz'),
    (['--wait-subscribers', '-1'], '--wait-subscribers must be >= 0'),
    (['--wait-timeout-s', '-1'], '--wait-timeout-s must be a finite time >= 0 s'),
    (['--wait-timeout-s', 'nan'], '--wait-timeout-s must be a finite time >= 0 s'),
    (['--ack-every', '-1'], '--ack-every must be 0 (off) or 1-999'),
    (['--ack-every', '1000'], '--ack-every must be 0 (off) or 1-999'),
    (['--lockstep', '/mrac/output', '--lockstep-timeout-s', '0'],
     '--lockstep-timeout-s must be a finite time > 0 s'),
    (['--lockstep', '/mrac/output', '--ahead', '0'], '--ahead must be 1-999'),
    (['--ahead', '5'], '--ahead applies to lock-step only'),
    (['--lockstep', 'mrac/output'], '--lockstep needs an absolute topic name'),
    (['--topics', '/plant/state', '--lockstep', '/plant/state'], 'is also a replayed topic'),
    (['--topics', '/nope'], "no topic(s) ['/nope'] in the bag"),
])
def test_bad_options_are_refused_with_one_line(bag, args, text):
    line = one_line_error(run_replay(str(bag), *args), 2)
    assert text in line, line


def test_a_missing_bag_is_one_line_exit_2(tmp_path):
    line = one_line_error(run_replay(str(tmp_path / 'nothing')), 2)
    assert 'no such bag' in line
